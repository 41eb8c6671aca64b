"""Results of a closed-loop run: steps.csv, trajectory.npz, summary.json, columns.json and
the summary table (docs/results.md).

A run's folder is written atomically: `stage(out)` makes a temporary folder beside it, the
files (and figures) go there, and `commit(stage, out)` replaces `out` only then; a run that
fails or is interrupted leaves an earlier `out` untouched and its files in `out.partial/`
(`commit_partial`), with `partial` (the reason) in its summary.json. `load(DIR)` reads a
run folder back.

Modules: `schema` (the files' columns and arrays with units), `summary` (`RunResults`, the
summary and its table), `files` (writing the files), `folders` (atomic run folders),
`reader` (loading and checking them).
"""

from .files import (
    save_npz,
    strict_json,
    write_columns_json,
    write_files,
    write_json,
    write_steps_csv,
)
from .folders import (
    commit,
    commit_partial,
    discard,
    partial_dir,
    stage,
    staged_files,
    write_all,
)
from .reader import (
    ResultFileError,
    Run,
    load,
    load_run,
    load_steps,
    load_summary,
    load_trajectory,
)
from .schema import (
    FILES,
    OPTIONAL_STEP_COLUMNS,
    OPTIONAL_TRAJECTORY_ARRAYS,
    REQUIRED_STEP_COLUMNS,
    STEP_COLUMNS,
    STEP_UNITS,
    STEPS_FILE,
    SUMMARY_FILE,
    TRAJECTORY_ARRAYS,
    TRAJECTORY_FILE,
    TRAJECTORY_UNITS,
)
from .summary import (
    REACH_TOL,
    SETTLE_TOL,
    RunResults,
    format_summary,
    settle_steps,
    sine_lag,
    summarize,
)

__all__ = [
    "FILES",
    "OPTIONAL_STEP_COLUMNS",
    "OPTIONAL_TRAJECTORY_ARRAYS",
    "REACH_TOL",
    "REQUIRED_STEP_COLUMNS",
    "SETTLE_TOL",
    "STEPS_FILE",
    "STEP_COLUMNS",
    "STEP_UNITS",
    "SUMMARY_FILE",
    "TRAJECTORY_ARRAYS",
    "TRAJECTORY_FILE",
    "TRAJECTORY_UNITS",
    "ResultFileError",
    "Run",
    "RunResults",
    "commit",
    "commit_partial",
    "discard",
    "format_summary",
    "load",
    "load_run",
    "load_steps",
    "load_summary",
    "load_trajectory",
    "partial_dir",
    "save_npz",
    "settle_steps",
    "sine_lag",
    "stage",
    "staged_files",
    "strict_json",
    "summarize",
    "write_all",
    "write_columns_json",
    "write_files",
    "write_json",
    "write_steps_csv",
]
