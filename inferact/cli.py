"""The ``inferact`` command: a thin dispatcher over the subcommands each package registers.

Each module in ``COMMAND_MODULES`` exposes ``register(subparsers)``, adding its own
subcommand group with a ``func(args) -> int`` default. User errors
(:class:`inferact.errors.InferactError`) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from inferact.errors import InferactError

COMMAND_MODULES = (
    "inferact.motion.cli",
    "inferact.scene.cli",
    "inferact.viz.cli",
    "inferact.rl.track_cli",
    "inferact.layout.cli",
    "inferact.harness.bench",
    "baselines.summon.cli",
    "inferact.harness.suite_cli",
    "inferact.harness.runs_cli",
    "inferact.export.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="inferact",
        description="Physics-based scene layout generation from human motion (INFERACT reproduction).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InferactError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
