"""Monte Carlo studies of the closed loop: `python -m rabbit.study KIND --trials N --out DIR`.

A study is many independent trials, each one closed-loop run with its own random numbers;
it reports the survival rate per class (e.g. per pulse magnitude) with 95 % Wilson
intervals, the magnitude of 50 % survival and the speed error of the survivors
(docs/studies.md). The trials run on a local process pool or on a Dask distributed cluster,
with the same rows for the same seed either way.

    run_study(kind, trials, out, workers=..., scheduler=..., seed=...)  the whole study
    run_trial(module, params, index, seed)                             one trial's row
    get_kind(name), register(name, module), kind_names()               the registry
    wilson_interval(k, n)                                              the 95 % interval
"""

from __future__ import annotations

from .kinds import Kind, get_kind, kind_names, register, run_trial, trial_rng, trial_seed
from .runner import run_study
from .stats import wilson_interval

__all__ = [
    "Kind",
    "get_kind",
    "kind_names",
    "register",
    "run_study",
    "run_trial",
    "trial_rng",
    "trial_seed",
    "wilson_interval",
]
