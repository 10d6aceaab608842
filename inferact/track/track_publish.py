"""``inferact track publish RUN... --out results/tracker``: a tracker run's results into the committed tables.

Per run: its learning curve (``learning_curve.csv`` / ``.png``, tracking score and success vs
env steps and vs wall minutes) is copied to ``OUT/cpu|gpu/<run name>/``, and one record per
clip goes into ``OUT/summary.json`` (``{"records": [...]}``). A record is keyed by (motion,
backend, device, run name): publishing the same run again replaces its records, never
duplicates them. Everything comes from the run folder (config, meta, summary, metrics); nothing
is typed by hand. A run made with an altered catalogue object (``scripts/support_height_trial.py``, which
leaves ``support_override.json`` in the run folder) says so in its records, whose command is then that
script's, and the file is copied beside its curve.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from inferact.errors import InferactError
from inferact.runs.run_dir import segment_commits, segment_machines

KEY = ("motion", "backend", "device", "run")
OVERRIDE = "support_override.json"
"""Left in a run folder by scripts/support_height_trial.py: the catalogue object it changed, and the command."""


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InferactError(f"cannot read {path} ({type(exc).__name__}); is it a finished tracker run folder?") from None


def machine_kind(device: str | None) -> str:
    """'cpu' or 'gpu': the folder a run's curves go to (``results/tracker/cpu/``, ``.../gpu/``)."""
    return "cpu" if str(device or "cpu").startswith("cpu") else "gpu"


def run_name(run_dir: Path) -> str:
    """The folder name, with its parent's when it is a seed folder (``.../armchair/s0`` -> ``armchair_s0``)."""
    return f"{run_dir.parent.name}_{run_dir.name}" if re.fullmatch(r"s\d+", run_dir.name) else run_dir.name


def run_records(run_dir: Path) -> list[dict]:
    """One record per clip of a tracker run folder's latest evaluation."""
    for name in ("config.json", "meta.json", "summary.json"):
        if not (run_dir / name).is_file():
            raise InferactError(f"{run_dir} has no {name}; publish a tracker run folder after training (inferact track train)")
    config, meta, summary = (_read_json(run_dir / n) for n in ("config.json", "meta.json", "summary.json"))
    backend = config.get("env", {}).get("backend") or meta.get("backend", "mjx")
    argv = meta.get("argv") or []
    commits, machines = segment_commits(meta), segment_machines(meta)  # a run continued over several calls may span both
    override = _read_json(run_dir / OVERRIDE) if (run_dir / OVERRIDE).is_file() else None
    command = " ".join(["inferact", *argv[1:]]) if argv else None
    records = []
    for clip in summary["clips"]:
        records.append({
            "motion": clip["motion"],
            "layout": clip.get("layout"),
            "backend": backend,
            "threads": meta.get("threads"),
            "device": summary.get("device") or meta.get("device"),
            "machines": machines,
            **({"packages": meta["packages"]} if isinstance(meta.get("packages"), dict) else {}),  # jax, mujoco, ... it ran with
            "preset": config.get("preset"),
            "train_minutes": round(float(clip["train_minutes"]), 2),
            "env_steps": int(clip["env_steps"]),
            "success": clip["success"],
            "tracking_score": clip["tracking_score"],
            "eval_rollouts": clip["num_rollouts"],
            "finished": bool(summary.get("finished")),
            "command": " ".join(override["command"]) if override else command,
            "commit": summary.get("commit"),
            "segment_commits": commits or [summary.get("commit")],
            "date": (meta.get("end_time") or meta.get("start_time") or "")[:10],
            "run": run_name(run_dir),
            **({"support_override": {k: override[k] for k in ("object", "support_height", "catalogue_support_height")}}
               if override else {}),
        })
    return records


def publish(run_dirs: list[Path], out: Path) -> tuple[Path, list[dict]]:
    """Merge the runs' records into ``out/summary.json`` and copy their learning curves; returns (path, records)."""
    per_run = [run_records(d) for d in run_dirs]  # every input checked before anything is written
    new = [r for records in per_run for r in records]
    summary_path = out / "summary.json"
    old = _read_json(summary_path).get("records", []) if summary_path.exists() else []
    keys = {tuple(r.get(k) for k in KEY) for r in new}
    merged = [r for r in old if tuple(r.get(k) for k in KEY) not in keys] + new
    merged.sort(key=lambda r: (str(r.get("backend")), str(r.get("motion")), str(r.get("device")), str(r.get("run"))))
    from inferact.track.tracker import write_learning_curve

    for d, records in zip(run_dirs, per_run):
        write_learning_curve(d)  # derived from metrics.jsonl, so the copy matches the run's records
        dest = out / machine_kind(records[0]["device"]) / records[0]["run"]
        dest.mkdir(parents=True, exist_ok=True)
        for name in ("learning_curve.csv", "learning_curve.png", "summary.json", "config.json", OVERRIDE):
            if (d / name).is_file():
                shutil.copyfile(d / name, dest / name)
    out.mkdir(parents=True, exist_ok=True)
    tmp = summary_path.with_name(summary_path.name + ".tmp")
    tmp.write_text(json.dumps({"records": merged}, indent=2) + "\n")
    tmp.replace(summary_path)
    return summary_path, new


def cmd_publish(args) -> int:
    from inferact.runs.cli_checks import check_output_folder

    check_output_folder(args.out, "--out")  # a file or an unwritable --out is one line, before any run is read
    path, records = publish([Path(d) for d in args.run_dir], Path(args.out))
    for r in records:
        print(f"{r['motion']:28s} {r['backend']:6s} success {r['success']:.2f}  tracking {r['tracking_score']:.3f}  "
              f"{r['train_minutes']:.1f} min  {r['env_steps'] / 1e6:.1f}M steps")
    print(f"wrote {len(records)} records to {path}")
    return 0


def register_publish(subparsers) -> None:
    p = subparsers.add_parser("publish", help="copy runs' learning curves and records into results/tracker",
                              description="Merge tracker runs' final evaluations into OUT/summary.json (one record per "
                                          "clip, replacing the same run's older records) and copy their learning curves.")
    p.add_argument("run_dir", nargs="+", help="tracker run folders (inferact track train --out ...)")
    p.add_argument("--out", default="results/tracker", help="results folder (default results/tracker)")
    p.set_defaults(func=cmd_publish)
