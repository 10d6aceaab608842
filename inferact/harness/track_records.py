"""Records of finished tracker runs in a results file (``results/tracker/summary.json``).

The file is ``{"records": [...]}``, one record per clip and evaluation, so runs of different
backends and devices (MJX on a GPU, native MuJoCo on the CPU) sit side by side. A record is
read off the run folder the tracker wrote (``config.json``, ``meta.json``, ``summary.json``)
and, when given, the JSON of ``inferact track eval RUN --json`` on that folder.
"""

from __future__ import annotations

import json
from pathlib import Path

from inferact.errors import InferactError


def _read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise InferactError(f"{path} is missing; {what}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InferactError(f"{path} is not valid JSON ({exc.msg}); {what}") from None


def run_records(run_dir: Path, eval_result: dict | None = None) -> list[dict]:
    """One record per clip of the tracker run in ``run_dir``.

    Success and tracking score come from ``eval_result`` (``track eval --json`` output) when
    given, else from the run's own final evaluation in ``summary.json``.
    """
    config = _read_json(run_dir / "config.json", "is this a tracker run folder (inferact track train --out)?")
    meta = _read_json(run_dir / "meta.json", "the run folder lost its provenance; rerun the training")
    summary = _read_json(run_dir / "summary.json", "the run has not finished a training call yet")
    argv = meta.get("argv") or []
    command = " ".join(["inferact", *argv[1:]])
    clips = {c["motion"]: c for c in (eval_result or summary)["clips"]}
    records = []
    for clip in summary["clips"]:
        result = clips.get(clip["motion"])
        if result is None:
            raise InferactError(f"the evaluation has no clip {clip['motion']!r}; evaluate this run folder ({run_dir})")
        records.append({
            "motion": clip["motion"],
            "layout": clip["layout"],
            "backend": config.get("env", {}).get("backend", "mjx"),
            "device": meta.get("device"),
            "preset": config.get("preset"),
            "train_minutes": round(float(summary["train_minutes"]), 3),
            "env_steps": int(summary["env_steps"]),
            "success": float(result["success_rate"] if "success_rate" in result else result["success"]),
            "tracking_score": float(result["tracking_score"]),
            "eval_rollouts": len(result["scores"]) if "scores" in result else int(result["num_rollouts"]),
            "command": command,
            "commit": (meta.get("git") or {}).get("commit"),
            "date": meta.get("end_time") or meta.get("start_time"),
        })
    return records


def append_records(results_path: Path, records: list[dict]) -> int:
    """Append ``records`` to the results file (created if absent); returns the new record count."""
    data = {"records": []}
    if results_path.exists():
        data = _read_json(results_path, "fix or remove the results file")
        if not isinstance(data.get("records"), list):
            raise InferactError(f"{results_path} has no 'records' list; it must be {{\"records\": [...]}}")
    data["records"].extend(records)
    results_path.parent.mkdir(parents=True, exist_ok=True)
    results_path.write_text(json.dumps(data, indent=2) + "\n")
    return len(data["records"])
