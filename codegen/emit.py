"""C emitter: one context collects CasADi functions for one C file and prints it as text.

The printer returns strings (source, header, manifest entries); `rabbit_codegen.write` does the
disk I/O. Every function is checked at generation for free symbols, stamped with its
operation count, and documented (array layouts, units) in the header.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field

import casadi as ca

C_INT = "long long int"
CODEGEN_OPTIONS = {
    "with_header": False,
    "verbose": False,
    "casadi_real": "double",
    "casadi_int": C_INT,
}


class FreeSymbolError(ValueError):
    """An expression uses a symbol that is not one of its function's declared inputs."""


@dataclass(frozen=True)
class Port:
    """One input or output: name, dense shape (rows, cols) and a doc with units and layout."""

    name: str
    rows: int
    cols: int
    doc: str

    @property
    def size(self) -> int:
        return self.rows * self.cols

    def as_dict(self) -> dict:
        return {"name": self.name, "rows": self.rows, "cols": self.cols, "doc": self.doc}


@dataclass
class Emitted:
    function: ca.Function
    doc: str
    inputs: list[Port]
    outputs: list[Port]

    @property
    def name(self) -> str:
        return self.function.name()

    def work_sizes(self) -> dict:
        f = self.function
        return {"sz_arg": f.sz_arg(), "sz_res": f.sz_res(), "sz_iw": f.sz_iw(), "sz_w": f.sz_w()}

    def manifest_entry(self, file: str) -> dict:
        return {
            "file": file,
            "doc": self.doc,
            "inputs": [p.as_dict() for p in self.inputs],
            "outputs": [p.as_dict() for p in self.outputs],
            "n_instructions": int(self.function.n_instructions()),
            **self.work_sizes(),
        }


def _cost(f) -> str:
    """The kernel's scalar operation count: the function expanded to scalar operations (a
    wrapper's own count only says how many calls it makes). Loops over substeps expand to all
    their slots, which the doc of such a function explains."""
    try:
        ops = int(f.expand().n_instructions())
    except Exception:  # not expandable (e.g. external calls): the wrapper's count
        return f"{int(f.n_instructions())} wrapper instructions (not expandable)"
    if f.is_a("SXFunction"):
        return f"{ops} scalar operations"
    return f"{ops} scalar operations when expanded ({int(f.n_instructions())} wrapper nodes)"


def _dense(expr):
    return ca.densify(expr)


def _check_free_symbols(name: str, inputs: list, outputs: list) -> None:
    declared = set()
    for _, sym, _ in inputs:
        if isinstance(sym, ca.SX):
            declared.update(str(s) for s in ca.symvar(sym))
    for oname, expr, _ in outputs:
        if not isinstance(expr, ca.SX):
            continue
        free = sorted({str(s) for s in ca.symvar(expr)} - declared)
        if free:
            raise FreeSymbolError(
                f"{name}: output '{oname}' depends on {', '.join(free)}, "
                "which is not a declared input"
            )


@dataclass
class CModule:
    """The functions of one generated C file, e.g. rabbit_model.c."""

    name: str
    summary: str
    source_module: str
    functions: list[Emitted] = field(default_factory=list)

    def add(self, name: str, doc: str, inputs: list, outputs: list) -> ca.Function:
        """Add `name`(inputs) -> outputs; inputs/outputs are (name, expression, doc) triples."""
        if not name.startswith("rabbit_"):
            raise ValueError(f"generated function {name!r} must carry the rabbit_ prefix")
        _check_free_symbols(name, inputs, outputs)
        f = ca.Function(
            name,
            [sym for _, sym, _ in inputs],
            [_dense(expr) for _, expr, _ in outputs],
            [n for n, _, _ in inputs],
            [n for n, _, _ in outputs],
            {"cse": True},
        )
        return self.add_function(f, doc, [d for *_, d in inputs], [d for *_, d in outputs])

    def add_function(self, f: ca.Function, doc: str, in_docs: list, out_docs: list) -> ca.Function:
        """Add an already built (e.g. MX) function with per-port docs."""
        ports_in = [
            Port(f.name_in(i), f.size1_in(i), f.size2_in(i), in_docs[i]) for i in range(f.n_in())
        ]
        ports_out = [
            Port(f.name_out(i), f.size1_out(i), f.size2_out(i), out_docs[i])
            for i in range(f.n_out())
        ]
        for i in range(f.n_out()):
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"{f.name()}: output {f.name_out(i)} must be dense")
        self.functions.append(Emitted(f, doc, ports_in, ports_out))
        return f

    def c_source(self, stamp: str) -> str:
        cg = ca.CodeGenerator(f"{self.name}.c", {**CODEGEN_OPTIONS, "prefix": f"{self.name}_cg_"})
        for e in self.functions:
            cg.add(e.function)
        body = cg.dump()
        return stamp + _silence_unused(body)

    def c_header(self, stamp: str) -> str:
        guard = f"{self.name.upper()}_H"
        lines = [
            stamp.rstrip("\n"),
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            f"/* {self.summary} */",
            "",
            "#ifdef __cplusplus",
            'extern "C" {',
            "#endif",
            "",
        ]
        for e in self.functions:
            lines += _declaration(e)
        lines += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""]
        return "\n".join(lines)


def _silence_unused(body: str) -> str:
    """CasADi's static kernels take (iw, w, mem) even when unused: mark them for -Wextra."""
    out = []
    for line in body.splitlines(keepends=True):
        out.append(line)
        if line.startswith("static int casadi_f") and line.rstrip().endswith("{"):
            out.append("  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n")
        elif "_release(int mem) {" in line:
            out.append("  (void)mem;\n")
    return "".join(out)


def _declaration(e: Emitted) -> list[str]:
    upper = e.name.upper()
    sizes = e.work_sizes()
    lines = textwrap.wrap(f"{e.name}: {e.doc}", 92, break_on_hyphens=False)
    doc = ["/* " + lines[0], *(" * " + line for line in lines[1:]), " *"]
    doc.append(" * Inputs (arg[i], dense, column-major):")
    for i, p in enumerate(e.inputs):
        doc.append(f" *   arg[{i}] {p.name} [{p.rows}x{p.cols}]: {p.doc}")
    doc.append(" * Outputs (res[i], dense, column-major; a null res[i] is skipped):")
    for i, p in enumerate(e.outputs):
        doc.append(f" *   res[{i}] {p.name} [{p.rows}x{p.cols}]: {p.doc}")
    doc.append(
        f" * Work: arg[{sizes['sz_arg']}] res[{sizes['sz_res']}] iw[{sizes['sz_iw']}] "
        f"w[{sizes['sz_w']}] (caller-owned: no heap, no globals; mem is ignored, pass 0)."
    )
    doc.append(f" * Cost: {_cost(e.function)}.")
    doc.append(" * Returns 0 on success. */")
    macros = [f"#define {upper}_SZ_{k[3:].upper()} {v}" for k, v in sizes.items()]
    macros += [f"#define {upper}_N_IN {len(e.inputs)}", f"#define {upper}_N_OUT {len(e.outputs)}"]
    for kind, ports in (("inputs", e.inputs), ("outputs", e.outputs)):
        names = [p.name.upper() for p in ports]
        if len(set(names)) != len(names) or not all(n.isidentifier() for n in names):
            raise ValueError(f"{e.name}: {kind} {names} do not make distinct C macro names")
    macros += [f"#define {upper}_ARG_{p.name.upper()} {i}" for i, p in enumerate(e.inputs)]
    macros += [f"#define {upper}_RES_{p.name.upper()} {i}" for i, p in enumerate(e.outputs)]
    return [
        *doc,
        *macros,
        f"int {e.name}(const double** arg, double** res, {C_INT}* iw, double* w, int mem);",
        f"int {e.name}_work({C_INT}* sz_arg, {C_INT}* sz_res, {C_INT}* sz_iw, {C_INT}* sz_w);",
        "",
    ]
