#!/usr/bin/env python3
"""Re-evaluate a published Table 1 cell's controller, optionally under changed env settings, without training.

A cell published under ``results/table1_<preset>/<motion>/<method>/s<seed>/`` keeps its run folder with portable
paths (``<motion:STEM>``, ``<root>/...``). This copies that run (and the same motion's other published cells, which
it may refer to: SUMMON in physics reads the SUMMON cell's layout) into a scratch suite root, makes the paths local,
applies ``--set`` env overrides to the copy's config and evaluates it as ``inferact track eval`` (SUMMON in
physics) or ``inferact layout eval`` (layout methods) would. The published cell is not changed.

    python scripts/reevaluate_cell.py results/table1_cpu/armchair/summon_physics/s0 --motions CLIPS \\
        --set env.max_penetration=0.02

Used for protocol row 20: whether a rule adopted after a cell was trained changes that cell's evaluation.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _local_motions(identity: dict, motions_dir: Path) -> dict[str, str]:
    """Local clip path -> None for every clip stem the cell's identity hashes (to_local's identity form)."""
    out = {}
    for stem in identity.get("inputs") or {}:
        found = sorted(p for p in motions_dir.glob(f"{stem}.*") if p.suffix in (".npy", ".npz"))
        if not found:
            raise SystemExit(f"error: no clip {stem}.npy / .npz in {motions_dir}; pass the folder the cell trained on with --motions")
        out[str(found[0].resolve())] = None
    return out


def _override(config_path: Path, overrides: list[str], kind: str) -> None:
    from inferact.runs.overrides import apply_overrides

    if kind == "tracker":
        from inferact.track.tracker import config_from_dict, config_to_dict
    else:
        from inferact.layout.dual import config_from_dict, config_to_dict
    cfg = apply_overrides(config_from_dict(json.loads(config_path.read_text())), overrides)
    config_path.write_text(json.dumps(config_to_dict(cfg), indent=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cell", type=Path, help="a published cell folder (holding record.json and run/)")
    ap.add_argument("--motions", type=Path, required=True, help="the folder of clips the cell trained on")
    ap.add_argument("--set", nargs="*", default=[], metavar="env.KEY=VALUE",
                    help="env overrides for the evaluation, e.g. env.max_penetration=0.02")
    ap.add_argument("--rollouts", type=int, default=16, help="perturbed rollouts (default 16)")
    args = ap.parse_args(argv)

    for item in args.set:
        if not item.startswith("env."):
            raise SystemExit(f"error: --set {item}: only env.* settings change an evaluation; training settings need a new run")
    record_path = args.cell / "record.json"
    if not record_path.exists() or not (args.cell / "run").is_dir():
        raise SystemExit(f"error: {args.cell} is not a published cell (no record.json and run/); pass results/table1_<preset>/<motion>/<method>/s<seed>")
    record = json.loads(record_path.read_text())
    identity = {**record["identity"], "inputs": _local_motions(record["identity"], args.motions)}
    motion_dir = args.cell.parent.parent  # results/table1_<preset>/<motion>

    from inferact.harness.publish import copy_run_local

    with tempfile.TemporaryDirectory(prefix="reevaluate_") as tmp:
        root = Path(tmp)
        for method_dir in motion_dir.iterdir():  # every published cell of this motion, where <root>/... may point
            for seed_dir in method_dir.glob("s*"):
                if (seed_dir / "run").is_dir():
                    copy_run_local(seed_dir / "run", root / record["suite"] / method_dir.name / motion_dir.name
                                   / seed_dir.name, identity, root)
        run = root / record["suite"] / record["method"] / record["motion"] / f"s{record['seed']}"
        if (run / "tracker" / "config.json").exists():  # SUMMON in physics: the tracker trained on SUMMON's layout
            from inferact.eval.tracking import EvalConfig
            from inferact.track.tracker import evaluate_run

            if args.set:
                _override(run / "tracker" / "config.json", args.set, "tracker")
            result, _ = evaluate_run(run / "tracker", EvalConfig(num_rollouts=args.rollouts))
            out = {"tracking_score": result["tracking_score"], "success_rate": result["success_rate"]}
        else:
            from inferact.layout.cli import evaluate_run

            if args.set:
                _override(run / "config.json", args.set, "layout")
            records = evaluate_run(run, args.rollouts)["records"]
            out = {"tracking_score": records[0]["tracking_score"], "success_rate": records[0]["success"]}
    print(json.dumps({"cell": str(args.cell), "set": args.set, "published": {"tracking_score": record["tracking_score"],
                      "success_rate": record["success"]}, "reevaluated": out, "rollouts": args.rollouts}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
