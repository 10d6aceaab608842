"""``inferact baseline summon-suite``: kinematic SUMMON over the procedural suite or a folder of clips.

Procedural motions are placed with their ground-truth class given (the acceptance setting);
real clips are cropped to their sit / lie window and placed with no class known (every
candidate is tried). One record per motion goes to ``summary.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from inferact.errors import InferactError

PROCEDURAL_SUITE = (("sit", 0.25), ("sit", 0.45), ("sit", 0.55), ("sit", 0.75), ("lie", 0.2), ("lie", 0.45))
"""(kind, support height) of the procedural suite, seed 0 unless told otherwise."""
MOTION_SUFFIXES = (".npy", ".npz")


def support_centre(spec, x: float, y: float, yaw: float) -> np.ndarray:
    """World xy of an object's support centre: its origin plus the yawed ``ObjectSpec.support_center``."""
    sx, sy = spec.support_center
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([x + c * sx - s * sy, y + s * sx + c * sy])


def support_centre_error(result, objects, motion) -> float | None:
    """xy distance between the first ground-truth box centre and the nearest placed object's support centre.

    The ground-truth object is a plain box whose origin is its support centre; comparing
    support centres stays fair when the chosen object's footprint differs from that box (a
    chair's backrest moves its origin off the seat's centre).
    """
    if not motion.layout or not result.clusters:
        return None
    by_name = {o.name: o for o in objects}
    gt = np.array([motion.layout[0].x, motion.layout[0].y])
    return float(min(np.hypot(*(support_centre(by_name[c.object], c.x, c.y, c.yaw) - gt)) for c in result.clusters))


def summary_record(result, objects, motion) -> dict:
    """The summary.json record of one kinematic SUMMON result."""
    placement_error = support_centre_error(result, objects, motion)
    first = result.placement_error[0] if result.placement_error else None
    return {
        "motion": result.motion,
        "method": "summon",
        "status": result.status,
        "category": result.category,
        "object": result.clusters[0].object if result.clusters else None,
        "placement": [result.clusters[0].x, result.clusters[0].y, result.clusters[0].yaw] if result.clusters else None,
        "placement_error": placement_error,
        "placement_error_compares": "support centres (object origin + yawed support_center vs ground-truth box centre)" if placement_error is not None else None,
        "origin_error": first["position_error"] if first else None,
        "yaw_error_deg": first["yaw_error_deg"] if first else None,
        "num_clusters": len(result.clusters),
        "non_collision": result.non_collision,
        "success": result.success,
        "seconds": result.timings.get("total_s"),
    }


def suite_motions(source: str, seeds: list[int], fps: float):
    """(motion, category) pairs: the procedural suite, or every sit / lie clip of a folder (cropped, class unknown)."""
    if source == "procedural":
        from inferact.motion.procedural import synthesize

        for kind, height in PROCEDURAL_SUITE:
            for seed in seeds:
                m = synthesize(kind, height, seed=seed, fps=fps)
                yield m, m.layout[0].category
        return
    folder = Path(source)
    if not folder.is_dir():
        raise InferactError(f"--motions {source}: not a folder; pass 'procedural' or a folder of .npy / .npz clips")
    files = sorted(p for p in folder.iterdir() if p.suffix in MOTION_SUFFIXES)
    if not files:
        raise InferactError(f"--motions {source}: no .npy or .npz clips in it")
    from inferact.motion.load import load_motion

    for path in files:
        try:
            m = load_motion(path, fps=fps, crop="auto")
        except InferactError as exc:  # no sit / lie window: not a clip for this baseline
            print(f"skip {path.name}: {exc}")
            continue
        yield m, None


def run_suite(source: str, out: Path, seeds: list[int], fps: float = 30.0, objects_source: str = "builtin") -> list[dict]:
    from baselines.summon.run import run_summon
    from inferact.scene.catalogue import load_objects

    objects = load_objects(objects_source)
    records = []
    out.mkdir(parents=True, exist_ok=True)
    for motion, category in suite_motions(source, seeds, fps):
        t = time.perf_counter()
        result = run_summon(motion, objects, category=category)
        rec = summary_record(result, objects, motion)
        rec["seconds"] = time.perf_counter() - t
        records.append(rec)
        err = "" if rec["placement_error"] is None else f" error {rec['placement_error']:.3f} m"
        nc = "" if rec["non_collision"] is None else f" non-collision {rec['non_collision']:.3f}"
        print(f"{motion.name}: {rec['object']}{err}{nc} ({rec['seconds']:.1f} s)", flush=True)
        (out / "summary.json").write_text(json.dumps(records, indent=2) + "\n")  # after every motion: partial runs keep their records
    return records


def register(sub) -> None:
    p = sub.add_parser("summon-suite", help="kinematic SUMMON on the procedural suite or a folder of sit / lie clips")
    p.add_argument("--motions", default="procedural", help="'procedural' (sit 0.25/0.45/0.55/0.75, lie 0.2/0.45) or a folder of clips")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="procedural seeds (default 0)")
    p.add_argument("--objects", default="builtin", help="candidate objects: builtin or a folder")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--out", required=True, help="folder for summary.json")
    p.set_defaults(func=run_suite_command)
    r = sub.add_parser("summon-report", help="merge summon-suite summaries into one summary.json and a markdown table")
    r.add_argument("summaries", nargs="+", help="summary.json files (or their folders) written by summon-suite / summon-physics")
    r.add_argument("--out", required=True, help="folder for the merged summary.json and summary.md")
    r.add_argument("--tolerance", type=float, default=0.15, help="placement error (m) counted as a pass in the table (default 0.15)")
    r.set_defaults(func=report_command)


def run_suite_command(args) -> int:
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InferactError(f"--out {out} is a file; pass a folder")
    records = run_suite(args.motions, out, args.seeds, args.fps, args.objects)
    print(f"wrote {len(records)} records to {out / 'summary.json'}")
    return 0


def _fmt(value, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def report_table(records: list[dict], tolerance: float) -> str:
    """Markdown: one row per record, then the pass counts of the records with a ground truth."""
    lines = ["| motion | method | object | placement error (m) | yaw error (°) | non-collision | success |", "|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(
            f"| {r['motion']} | {r['method']} | {r['object'] or 'none (' + str(r.get('status')) + ')'} | {_fmt(r.get('placement_error'), '.3f')} "
            f"| {_fmt(r.get('yaw_error_deg'), '.1f')} | {_fmt(r.get('non_collision'), '.3f')} | {_fmt(r.get('success'), '')} |"
        )
    known = [r for r in records if r.get("placement_error") is not None]
    if known:
        kinds = sorted({r["motion"].split("_")[0] for r in known})
        lines.append("")
        for k in kinds:
            errs = np.array([r["placement_error"] for r in known if r["motion"].split("_")[0] == k])
            lines.append(f"- {k}: {int((errs < tolerance).sum())} of {len(errs)} within {tolerance} m (error {errs.min():.3f} to {errs.max():.3f} m, median {np.median(errs):.3f})")
    return "\n".join(lines) + "\n"


def report_command(args) -> int:
    records = []
    for src in args.summaries:
        path = Path(src) / "summary.json" if Path(src).is_dir() else Path(src)
        if not path.is_file():
            raise InferactError(f"{src}: no summary.json there; run `inferact baseline summon-suite --out DIR` first")
        try:
            part = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise InferactError(f"{path}: not valid JSON ({exc.msg}); rerun the suite that wrote it") from exc
        if not isinstance(part, list):
            raise InferactError(f"{path}: expected a list of records")
        for rec in part:
            rec.setdefault("source", str(path.parent))
        records.extend(part)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(records, indent=2) + "\n")
    (out / "summary.md").write_text(report_table(records, args.tolerance))
    print(f"wrote {len(records)} records to {out / 'summary.json'} and the table to {out / 'summary.md'}")
    return 0
