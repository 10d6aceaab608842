#!/usr/bin/env python3
"""A layout run folder's evaluation curve (``learning_curve.csv`` / ``.png``), as a published cell's, for runs that
are not suite cells (device calls, experiments):

    python scripts/layout_curve.py RUN --out results/layout_cpu/device_native/NAME

The points are the run's deterministic evaluations (``eval`` records of metrics.jsonl) and its final summary,
the footer names the run's command(s), commit(s) and device from its meta.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a layout run folder (holds metrics.jsonl, config.json, meta.json)")
    parser.add_argument("--out", type=Path, required=True, help="folder for learning_curve.csv and .png")
    args = parser.parse_args(argv)
    if not (args.run / "metrics.jsonl").is_file():
        parser.error(f"{args.run} holds no metrics.jsonl: give a layout run folder (layout train --out)")
    from inferact.harness.publish import layout_evals, write_layout_curve

    evals = layout_evals(args.run)
    if not evals:
        parser.error(f"{args.run} has no evaluation yet: nothing to plot")
    args.out.mkdir(parents=True, exist_ok=True)
    path = write_layout_curve(args.run, args.out)
    print(f"{path}: {len(evals)} points, last {evals[-1]['env_steps']} env steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
