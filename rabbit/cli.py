"""The `rabbit` command: one entry point for the toolkit's command-line tools.

rabbit simulate --scenario paper-step --out out/step     (python -m rabbit.simulate)
rabbit gait report --gait family                         (python -m rabbit.gait)
rabbit study push --trials 100 --out out/push            (python -m rabbit.study)
rabbit mjcf robot.xml                                    (python -m rabbit.mujoco.mjcf)
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "simulate": ("rabbit.simulate", "a scenario in closed loop, its results and figures"),
    "gait": ("rabbit.gait.__main__", "report, atlas, optimize, export gaits and families"),
    "study": ("rabbit.study.__main__", "Monte Carlo studies on a process pool or Dask"),
    "mjcf": ("rabbit.mujoco.mjcf", "the MuJoCo model (MJCF) of a model file"),
}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ("-h", "--help") or args[0] not in COMMANDS:
        lines = ["usage: rabbit COMMAND [ARGS...]   (rabbit COMMAND --help for its options)", ""]
        lines += [f"  {name:9s} {doc}" for name, (_, doc) in COMMANDS.items()]
        text = "\n".join(lines)
        if not args:  # a command is required: the usage, as an error (exit status 2)
            print(text, file=sys.stderr)
            return 2
        if args[0] not in ("-h", "--help"):
            print(
                f"error: rabbit: unknown command {args[0]!r}; the commands are "
                f"{', '.join(COMMANDS)} (see rabbit --help)",
                file=sys.stderr,
            )
            return 2
        print(text)
        return 0
    module = importlib.import_module(COMMANDS[args[0]][0])
    return int(module.main(args[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
