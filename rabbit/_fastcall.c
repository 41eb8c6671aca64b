/* _rabbit_fastcall: call a generated function with vector ports on float64 numpy arrays.
 *
 * A CPython extension the runtime compiles once per Python, NumPy and compiler
 * (rabbit/_fastcall.py) for the hot path of Model.forward_dynamics: ctypes spends about
 * 0.5 us per call on argument conversion, this module about 0.1 us. It does only the cases
 * it can do exactly: every input a 1-D C-contiguous float64 ndarray of its port's length
 * with finite entries (optional inputs may be None: the generated code reads a null
 * argument as zeros). For anything else it returns None and the caller takes the checked
 * path, which converts or raises a named error. Work arrays live on the C stack: calls
 * are reentrant and need no lock.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>

#define MAX_PORTS 8
#define MAX_PTR 64
#define MAX_IW 256
#define MAX_W 8192

typedef int (*casadi_fn)(const double** arg, double** res, long long int* iw, double* w,
                         int mem);

typedef struct {
  casadi_fn f;
  Py_ssize_t n_in, n_required;
  Py_ssize_t in_size[MAX_PORTS];
  Py_ssize_t out_size;
} spec;

static const char* const SPEC_NAME = "rabbit_fastcall.spec";

static void spec_free(PyObject* capsule) {
  PyMem_Free(PyCapsule_GetPointer(capsule, SPEC_NAME));
}

/* bind(address, in_sizes, n_required, out_size, sz_arg, sz_res, sz_iw, sz_w) -> spec */
static PyObject* bind(PyObject* self, PyObject* args) {
  unsigned long long address;
  PyObject* sizes;
  Py_ssize_t n_required, out_size, sz_arg, sz_res, sz_iw, sz_w, i;
  spec* s;
  (void)self;
  if (!PyArg_ParseTuple(args, "KO!nnnnnn", &address, &PyTuple_Type, &sizes, &n_required,
                        &out_size, &sz_arg, &sz_res, &sz_iw, &sz_w))
    return NULL;
  if (PyTuple_GET_SIZE(sizes) > MAX_PORTS || n_required > PyTuple_GET_SIZE(sizes) ||
      sz_arg > MAX_PTR || sz_res > MAX_PTR || sz_iw > MAX_IW || sz_w > MAX_W || out_size < 1) {
    PyErr_SetString(PyExc_ValueError, "rabbit_fastcall.bind: ports or work sizes out of range");
    return NULL;
  }
  s = PyMem_Malloc(sizeof *s);
  if (s == NULL) return PyErr_NoMemory();
  s->f = (casadi_fn)(uintptr_t)address;
  s->n_in = PyTuple_GET_SIZE(sizes);
  s->n_required = n_required;
  s->out_size = out_size;
  for (i = 0; i < s->n_in; ++i) {
    s->in_size[i] = PyLong_AsSsize_t(PyTuple_GET_ITEM(sizes, i));
    if (s->in_size[i] < 1) {
      PyMem_Free(s);
      if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "port sizes must be >= 1");
      return NULL;
    }
  }
  return PyCapsule_New(s, SPEC_NAME, spec_free);
}

/* The data of a finite 1-D C-contiguous float64 ndarray of n entries, else NULL. */
static const double* vector(PyObject* o, Py_ssize_t n) {
  PyArrayObject* a;
  const double* x;
  Py_ssize_t k;
  if (!PyArray_CheckExact(o)) return NULL;
  a = (PyArrayObject*)o;
  if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != n ||
      !PyArray_IS_C_CONTIGUOUS(a))
    return NULL;
  x = (const double*)PyArray_DATA(a);
  for (k = 0; k < n; ++k)
    if (!isfinite(x[k])) return NULL;
  return x;
}

/* call(spec, x0, x1, ...) -> the output as a new ndarray, or None (take the checked path). */
static PyObject* call(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {
  const spec* s;
  const double* arg[MAX_PTR] = {NULL};
  double* res[MAX_PTR] = {NULL};
  long long int iw[MAX_IW];
  double w[MAX_W];
  npy_intp dim;
  PyObject* out;
  Py_ssize_t i;
  int status;
  (void)self;
  if (nargs < 1 || (s = PyCapsule_GetPointer(args[0], SPEC_NAME)) == NULL) {
    if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "call(spec, inputs...)");
    return NULL;
  }
  if (nargs - 1 < s->n_required || nargs - 1 > s->n_in) Py_RETURN_NONE;
  for (i = 0; i < nargs - 1; ++i) {
    if (args[i + 1] == Py_None && i >= s->n_required) continue;
    if ((arg[i] = vector(args[i + 1], s->in_size[i])) == NULL) Py_RETURN_NONE;
  }
  dim = (npy_intp)s->out_size;
  out = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
  if (out == NULL) return NULL;
  res[0] = (double*)PyArray_DATA((PyArrayObject*)out);
  status = s->f(arg, res, iw, w, 0);
  if (status != 0) {
    Py_DECREF(out);
    return PyErr_Format(PyExc_RuntimeError, "generated function returned status %d", status);
  }
  return out;
}

static PyMethodDef methods[] = {
    {"bind", bind, METH_VARARGS, "bind(address, in_sizes, n_required, out_size, sz_*) -> spec"},
    {"call", (PyCFunction)(void (*)(void))call, METH_FASTCALL,
     "call(spec, inputs...) -> ndarray, or None for the checked path"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rabbit_fastcall",
                                    "Fast calls of generated functions on float64 arrays.",
                                    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rabbit_fastcall(void) {
  import_array();
  return PyModule_Create(&module);
}
