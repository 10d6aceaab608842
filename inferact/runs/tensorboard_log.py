"""A training run's scalars as a TensorBoard event file, rebuilt from its ``metrics.jsonl``.

Every training command (tracker, layout, summon-physics through the tracker) keeps its
records in ``metrics.jsonl`` and derives ``learning_curve.csv`` from them; this module
derives ``tensorboard/events.out.tfevents.inferact`` from the same records, so
``tensorboard --logdir runs/`` shows exactly what the CSV holds (plus the PPO losses,
samples/s and reward terms of the ``train`` records). The file is rebuilt whole (written
to a temporary folder, then renamed over the old one), so a resumed run never shows a
segment twice and a crash never leaves half a file.

Tags: ``<kind>/<metric>`` for scalars, ``<kind>/<metric>/<motion>`` for per-motion values,
where kind is ``train``, ``eval`` (tracker evaluations), ``window`` (layout generator
windows) or ``frame_value``; the step is the record's env steps.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

EVENTS_DIR = "tensorboard"
EVENTS_FILE = "events.out.tfevents.inferact"
_AXES = ("x", "y", "yaw")


def _number(value) -> float | None:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    return None


def record_scalars(record: dict) -> dict[str, float]:
    """The scalars of one metrics.jsonl record, by tag (strings and step counters left out)."""
    kind = record.get("kind", "train")
    out = {}
    for key, value in record.items():
        if key in ("kind", "env_steps", "iteration"):
            continue
        if key == "clips" and isinstance(value, list):  # tracker eval: per-clip score and success
            for clip in value:
                for metric in ("tracking_score", "success_rate", "contact_rate"):
                    v = _number(clip.get(metric))
                    if v is not None:
                        out[f"{kind}/{metric}/{clip['motion']}"] = v
        elif isinstance(value, dict):  # layout window: one value (or placement) per motion
            for motion, v in value.items():
                if isinstance(v, (list, tuple)) and len(v) == len(_AXES):
                    for axis, x in zip(_AXES, v):
                        if _number(x) is not None:
                            out[f"{kind}/{key}_{axis}/{motion}"] = float(x)
                elif _number(v) is not None:
                    out[f"{kind}/{key}/{motion}"] = float(v)
        elif _number(value) is not None:
            out[f"{kind}/{key}"] = float(value)
    return out


def write_events(run_dir: Path, records: list[dict], steps_per_iteration: int | None = None) -> Path:
    """Rewrite ``run_dir/tensorboard/`` from ``records``; returns the event file's path.

    Records without ``env_steps`` (frame-value updates) are placed at
    ``iteration * steps_per_iteration`` when that is given, else at their iteration.
    """
    from tensorboardX import SummaryWriter

    run_dir = Path(run_dir)
    final = run_dir / EVENTS_DIR
    tmp = run_dir / f".tmp_{EVENTS_DIR}_{os.getpid()}"
    old = run_dir / f".tmp_old_{EVENTS_DIR}_{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        writer = SummaryWriter(logdir=str(tmp), flush_secs=3600)
        for rec in records:
            step = rec.get("env_steps")
            if step is None:
                step = int(rec.get("iteration", 0)) * (steps_per_iteration or 1)
            walltime = rec.get("time")
            for tag, value in record_scalars(rec).items():
                writer.add_scalar(tag, value, global_step=int(step), walltime=walltime)
        writer.close()
        (written,) = list(tmp.glob("events.out.tfevents.*"))
        written.rename(tmp / EVENTS_FILE)
        if final.exists():
            final.rename(old)
        tmp.rename(final)
    except BaseException:  # an interrupt: the previous events stay under the final name, no temporary is left
        if old.exists() and not final.exists():
            old.rename(final)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return final / EVENTS_FILE
