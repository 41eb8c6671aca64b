"""Shared fixtures and an independent numpy re-implementation of the SPEC's kinematics.

Isolation: the whole session builds into a cache of its own (RABBIT_CACHE_DIR), reads the
repository's generated/ and core/ (RABBIT_GENERATED_DIR, RABBIT_CORE_DIR unset) and finds
the compiler as a user would (RABBIT_CC unset), so no test writes into the repository's
sources or the user's ~/.cache. That cache is build/test-cache/<worker> (one per
pytest-xdist worker; `make clean` removes it), kept between sessions: its libraries and
generated models are keyed by their sources and checked before use (rabbit._native), so a
session after an unchanged one compiles nothing. A session that finds the folder held by
another one builds into a temporary folder instead. A test that changes any RABBIT_*
variable does it through `monkeypatch` and the `fresh_library_cache` fixture, which waits
for background builds, empties rabbit._library._CACHE before the test and restores it after.

The numpy helpers below are written from SPEC section 3 alone (not from codegen/): every
point of the robot is a linear combination of the link directions
e(a) = (-cos a, sin a), with coefficients read off the SPEC formulas.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import rabbit
from rabbit import _library

REPO_ROOT = Path(__file__).resolve().parent.parent
GENERATED_DIR = REPO_ROOT / "generated"
MODELS_DIR = REPO_ROOT / "rabbit" / "models"
ENV_VARS = ("RABBIT_CACHE_DIR", "RABBIT_GENERATED_DIR", "RABBIT_CORE_DIR", "RABBIT_CC")
TEST_CACHE = REPO_ROOT / "build" / "test-cache"


@contextmanager
def _session_cache(tmp_path_factory) -> Iterator[Path]:
    """build/test-cache/<worker>, locked for the session; a temporary folder when it is held."""
    cache = TEST_CACHE / os.environ.get("PYTEST_XDIST_WORKER", "main")
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache.with_suffix(".lock"), "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            cache = tmp_path_factory.mktemp("rabbit-cache")
        yield cache


@pytest.fixture(scope="session", autouse=True)
def isolated_environment(tmp_path_factory):
    """The session's build cache (`_session_cache`); default generated/ and compiler lookup."""
    saved = {k: os.environ.get(k) for k in ENV_VARS}
    with _session_cache(tmp_path_factory) as cache:
        os.environ["RABBIT_CACHE_DIR"] = str(cache)
        os.environ.pop("RABBIT_GENERATED_DIR", None)
        os.environ.pop("RABBIT_CORE_DIR", None)
        os.environ.pop("RABBIT_CC", None)
        _library._CACHE.clear()
        yield cache
        _library._CACHE.clear()
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


_BACKGROUND: list[Future] = []  # model builds running in threads (they read RABBIT_* env)


@pytest.fixture
def fresh_library_cache():
    """An empty library cache for one test (which may change RABBIT_* env via monkeypatch).

    Background builds finish first, so that they never see the test's environment.
    """
    for future in _BACKGROUND:
        future.exception()  # wait; a failure is reported by the fixture that uses the result
    saved = dict(_library._CACHE)
    _library._CACHE.clear()
    yield
    _library._CACHE.clear()
    _library._CACHE.update(saved)


def has_c_compiler() -> bool:
    return shutil.which("gcc") is not None


requires_gcc = pytest.mark.skipif(not has_c_compiler(), reason="gcc is not installed")


@pytest.fixture(scope="session")
def _uniform_model_future():
    """Start generating and compiling the uniform-link model in the background (the library
    cache is keyed per model, and each build writes its own cache directory)."""
    with ThreadPoolExecutor(max_workers=1) as pool:
        future = pool.submit(rabbit.Model.load, "rabbit-uniform")
        _BACKGROUND.append(future)
        yield future


@pytest.fixture(scope="session")
def model():
    """RABBIT as built, compiled C when a compiler exists."""
    return rabbit.Model.load("rabbit")


@pytest.fixture(scope="session")
def uniform_model(_uniform_model_future):
    """The uniform-link model: generated into the (temporary) cache on first load."""
    return _uniform_model_future.result()


@pytest.fixture(scope="session")
def lib():
    """The compiled library of the committed generated/ (control_support.control_library)."""
    from control_support import control_library

    return control_library()


@pytest.fixture(scope="session")
def beta(lib):
    """beta of the M = 3 reference gait (control_support.reference_beta)."""
    from control_support import reference_beta

    return reference_beta(lib)


@pytest.fixture(scope="session")
def orbit(lib, beta):
    """The reference orbit's margins: stance and impact friction ratios, peak torque, step
    time."""
    from rabbit_codegen.zero_dynamics import DEFAULT_LIMITS, MARGIN_NAMES

    margins, _ = lib["rabbit_gait_m3_margins"](beta, np.array(DEFAULT_LIMITS))
    v = dict(zip(MARGIN_NAMES, np.ravel(margins), strict=True))
    stance, impact = float(v["max_friction_ratio"]), float(v["impulse_friction_ratio"])
    assert 0.0 < stance < impact  # the slip cases need a stance ratio below the impact's
    step_time = float(lib["rabbit_gait_m3_hzd"](beta)[1][0])
    return {"stance": stance, "impact": impact, "torque": float(v["peak_torque"]), "T": step_time}


@pytest.fixture(scope="session")
def casadi_model():
    """The same functions evaluated by CasADi (no compiled code)."""
    return rabbit.Model.load("rabbit", backend="casadi")


@pytest.fixture
def any_model(model):
    """The model of a test that holds for every model: RABBIT (tests/unit);
    tests/toolchain/test_uniform_model.py runs the same tests on the uniform-link model."""
    return model


# ---------------------------------------------------------------- random states


def random_configuration(rng: np.random.Generator) -> np.ndarray:
    """A generic walking-like posture (upper ends of the stance leg ahead, torso upright)."""
    nominal = np.array([1.75, 1.95, 1.6, 1.35, 1.2])
    return nominal + rng.uniform(-0.3, 0.3, 5)


def random_velocity(rng: np.random.Generator, scale: float = 1.5) -> np.ndarray:
    return rng.uniform(-scale, scale, 5)


# ---------------------------------------------------------------- independent kinematics

POINTS = ("knee_st", "hip", "head", "knee_sw", "foot_sw")
LINKS = ("stance tibia", "stance femur", "torso", "swing femur", "swing tibia")


def e(a):
    """Unit vector of a link at absolute angle a: clockwise from the backward horizontal."""
    a = np.asarray(a, dtype=float)
    return np.stack([-np.cos(a), np.sin(a)], axis=-1)


def de(a):
    """d e(a) / da."""
    a = np.asarray(a, dtype=float)
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


def point_coefficients(p) -> dict[str, np.ndarray]:
    """Each point = sum_k A[k] e(q_k) (stance foot at the origin), from SPEC section 3.

    knee_st = l_t e1; hip = knee_st + l_f e2; head = hip + l_T e3;
    knee_sw = hip - l_f e4; foot_sw = knee_sw - l_t e5. Link COMs: `com` is measured from
    the joint nearer the hip (torso: above the hip, femur: below the hip, tibia: below
    the knee).
    """
    lt, lf, lT = p.tibia.length, p.femur.length, p.torso.length
    ct, cf, cT = p.tibia.com, p.femur.com, p.torso.com
    return {
        "knee_st": np.array([lt, 0, 0, 0, 0]),
        "hip": np.array([lt, lf, 0, 0, 0]),
        "head": np.array([lt, lf, lT, 0, 0]),
        "knee_sw": np.array([lt, lf, 0, -lf, 0]),
        "foot_sw": np.array([lt, lf, 0, -lf, -lt]),
        "stance tibia": np.array([lt - ct, 0, 0, 0, 0]),
        "stance femur": np.array([lt, lf - cf, 0, 0, 0]),
        "torso": np.array([lt, lf, cT, 0, 0]),
        "swing femur": np.array([lt, lf, 0, -cf, 0]),
        "swing tibia": np.array([lt, lf, 0, -lf, -ct]),
    }


def link_masses(p) -> np.ndarray:
    return np.array([p.tibia.mass, p.femur.mass, p.torso.mass, p.femur.mass, p.tibia.mass])


def link_inertias(p) -> np.ndarray:
    return np.array(
        [p.tibia.inertia, p.femur.inertia, p.torso.inertia, p.femur.inertia, p.tibia.inertia]
    )


def position(p, name: str, q) -> np.ndarray:
    return point_coefficients(p)[name] @ e(q)


def jacobian(p, name: str, q) -> np.ndarray:
    """2x5: d position / dq, analytically."""
    return (point_coefficients(p)[name][:, None] * de(q)).T


def velocity(p, name: str, q, dq) -> np.ndarray:
    return jacobian(p, name, q) @ np.asarray(dq, dtype=float)


def link_states(p, q, dq, base_position=None, base_velocity=None):
    """COM positions and velocities (5x2 each) of the links, in order of q.

    The chain hangs from the point whose coordinates are the origin of the SPEC formulas
    (the stance foot); base_position/base_velocity move that point (zero by default).
    """
    p0 = np.zeros(2) if base_position is None else np.asarray(base_position, dtype=float)
    v0 = np.zeros(2) if base_velocity is None else np.asarray(base_velocity, dtype=float)
    r = np.array([p0 + position(p, link, q) for link in LINKS])
    v = np.array([v0 + velocity(p, link, q, dq) for link in LINKS])
    return r, v


def cross2(a, b):
    """z component of a x b for planar vectors (counter-clockwise positive)."""
    a, b = np.asarray(a), np.asarray(b)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def angular_momentum_ccw(p, r, v, dq, about, links=range(5)) -> float:
    """sum m (r - about) x v + I omega over `links`; omega = -dq (angles are clockwise)."""
    m, inertia = link_masses(p), link_inertias(p)
    dq = np.asarray(dq, dtype=float)
    return float(sum(m[i] * cross2(r[i] - about, v[i]) + inertia[i] * (-dq[i]) for i in links))


def kinetic_energy(p, v, dq) -> float:
    """sum 1/2 m |v|^2 + 1/2 I dq^2 (no rotor inertia)."""
    m, inertia = link_masses(p), link_inertias(p)
    return float(0.5 * np.sum(m * np.sum(v**2, axis=1)) + 0.5 * np.sum(inertia * dq**2))


def relative_angles(q) -> np.ndarray:
    """phi = (q2 - q1, q3 - q2, q3 - q4, q4 - q5) (SPEC section 3)."""
    q = np.asarray(q, dtype=float)
    return np.array([q[1] - q[0], q[2] - q[1], q[2] - q[3], q[3] - q[4]])
