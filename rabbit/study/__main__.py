"""python -m rabbit.study: Monte Carlo studies of the closed loop on a pool or a cluster.

    python -m rabbit.study KIND --trials N --out DIR [--workers K | --scheduler ADDRESS]
                           [--seed S] [--steps M] [--model NAME|PATH] [--gait G]
                           [--plant rigid|mujoco]

KIND `push`: torque pulses on all four joints for 20 % of step 3, at a random phase, a
stratified magnitude (0-250 N m) and both signs (positive and negative pulses reported
apart), on the default gait family at 1.0 m/s, on the rigid plant or on MuJoCo (--plant)
with the plant's default contact. Writes DIR/trials.csv (one row per trial),
DIR/summary.json (survival rate and its 95 % Wilson interval per magnitude class and sign,
the 50 % survival magnitude), DIR/survival.png
and DIR/speed_error.png, atomically (Ctrl-C: exit status 130, the completed trials in
DIR.partial/). --scheduler tcp://HOST:PORT runs the trials on a Dask distributed cluster
(pip install 'rabbit-biped[cluster]'); the same --seed gives the same trials.csv either way.
A bad argument: exit status 2 and one line on stderr (docs/studies.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._cli import Parser
from .._cli import run as run_cli
from .kinds import kind_names


def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="python -m rabbit.study",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("kind", metavar="KIND", choices=kind_names(), help=", ".join(kind_names()))
    parser.add_argument("--trials", type=int, required=True, help="number of trials")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local processes (default: all)")
    where.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler, tcp://HOST:PORT"
    )
    parser.add_argument("--seed", type=int, default=0, help="the study's seed (default 0)")
    parser.add_argument("--steps", type=int, default=None, help="steps per trial")
    parser.add_argument(
        "--model", default=None, metavar="NAME|PATH", help="the controller's robot (.toml, .urdf)"
    )
    parser.add_argument(
        "--gait", default=None, help="gait or family name or path (default: family)"
    )
    parser.add_argument(
        "--plant",
        choices=("rigid", "mujoco"),
        default=None,
        help="the plant engine of the trials (push; default rigid)",
    )
    parser.add_argument("--no-figures", action="store_true", help="no survival/speed figures")
    parser.add_argument(
        "--max-memory",
        type=float,
        default=None,
        metavar="GB",
        help="memory budget checked before the study (default $RABBIT_MAX_MEMORY or 8)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--debug", action="store_true", help="tracebacks for errors")
    args = parser.parse_args(argv)

    def body() -> int:
        from .report import format_summary
        from .runner import run_study

        summary = run_study(
            args.kind,
            args.trials,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            seed=args.seed,
            steps=args.steps,
            model=args.model,
            gait=args.gait,
            plant=args.plant,
            progress=not args.quiet,
            figures=not args.no_figures,
            command=["python", "-m", "rabbit.study", *(sys.argv[1:] if argv is None else argv)],
            max_memory=args.max_memory,
        )
        print(format_summary(summary))
        print(f"results in {args.out}/ ({', '.join(summary['files'])})")
        return 0

    return run_cli(body, args.debug)


if __name__ == "__main__":
    sys.exit(main())
