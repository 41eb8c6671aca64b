"""Shared helpers of the low level's tests: a library with the controller, gaits, and a run.

`control_library()` returns the compiled library of the committed generated/ (refusing stale
code), `reference_beta()` a contact-valid M = 3 gait, `walk_from()` a commanded run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rabbit import _library
from rabbit.sim.commanded import run_commanded, start_state
from rabbit.sim.low_level import LowLevel
from rabbit.sim.records import HybridResult

REPO_ROOT = Path(__file__).resolve().parent.parent
GAITS_DIR = REPO_ROOT / "rabbit" / "gaits"

# A contact-valid M = 3 reference gait (violation mask 0 with the default limits): 0.55 m/s,
# step 0.42 m, step time 0.764 s, delta^2 = 0.60, peak |u| = 12.9 N m on the orbit, torso
# 1.70 rad at impact. Found with IPOPT on the free data (minimum torque): the pre-impact
# pose on the guard and the interior column beta_2; beta_0, beta_1 follow by invariance.
REFERENCE_Q_MINUS = (
    1.8924482746545561,
    1.842448282299891,
    1.700000016681566,
    1.1525659239279262,
    1.5113627803569136,
)
REFERENCE_INTERIOR = (1.22510561477735, 1.9358237876119653, -0.03584395319920278, 3.541696097130432)


def control_library():
    """The committed generated library (model, gait, control and the C core). Stale
    generated code is an error (StaleGeneratedCodeError says: run `make generate`): no test
    regenerates code behind the user's back."""
    return _library.load_library("rabbit")


def reference_beta(lib) -> np.ndarray:
    """beta (4x4) of the M = 3 reference gait, rebuilt by rabbit_gait_m3_invariant."""
    q_minus = np.array(REFERENCE_Q_MINUS)
    interior = np.array(REFERENCE_INTERIOR).reshape(4, 1)
    return lib["rabbit_gait_m3_invariant"](q_minus, interior)[0]


def gait_file(name: str) -> tuple[int, np.ndarray] | None:
    """(M, beta) of rabbit/gaits/<name>.json, or None while the file does not exist."""
    path = GAITS_DIR / f"{name}.json"
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    beta = np.array(data["beta"], dtype=float)
    M = int(data["M"])
    assert beta.shape == (4, M + 1), f"{path}: beta must be 4x{M + 1}"
    return M, beta


def walk_from(sim: LowLevel, x0, beta, dbeta=None, **run) -> HybridResult:
    """A run of sim's low level from x0 in the C core (rabbit.sim.commanded.run_commanded;
    `run`: n_steps, t_final, hook, tau_dist)."""
    return run_commanded(sim.library, sim.options, start_state(x0, beta, dbeta), **run)


def pace_walker(family, v: float = 1.0, friction: float = 0.7):
    """A Walker on the family with the pace knob at demand v [m/s], 150 N m and friction mu,
    the rest the defaults (rabbit.walk_config.scenario)."""
    from rabbit import walk_config
    from rabbit.knobs import knob_map
    from rabbit.reachable import reachable_range
    from rabbit.scenario import Demand, Scenario
    from rabbit.sim.options import HybridOptions
    from rabbit.walk import Core, Walker

    sc = Scenario(name="t", knobs=("pace",), demand=Demand(initial=v))
    knobs = knob_map(family, sc.high_level)
    reach = reachable_range(knobs, sc.knobs, sc.high_level)
    opts = HybridOptions(torque_limit=150.0, friction=friction)
    cfg = walk_config.scenario(Core.of(family.library), sc, knobs, opts, reach)
    return Walker(family.library, cfg)


def paper_step_at(v: float, steps: int, model: str = "", feedback: str = "model"):
    """paper-step at the constant demand v [m/s] for `steps` steps, with the plant's model
    ("" = the controller's) and the high level's feedback."""
    import dataclasses

    from rabbit.scenario import Demand, load_scenario

    sc = load_scenario("paper-step")
    return dataclasses.replace(
        sc,
        demand=Demand(initial=v),
        steps=steps,
        plant=dataclasses.replace(sc.plant, model=model),
        high_level=dataclasses.replace(sc.high_level, feedback=feedback),
    )
