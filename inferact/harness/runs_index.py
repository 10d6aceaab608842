"""An index of run folders built from what they already hold (no second database).

A run folder is a directory under the root with ``meta.json``, ``cell.json`` (a suite
cell) or ``summary.json``; folders inside a run folder (``tracker/``, ``summon/``,
checkpoints) belong to it. Per run it reads ``config.json`` (or ``tracker/config.json``),
``meta.json`` (provenance; with issue-11 ``segments`` when present), ``summary.json`` /
``summon.json`` (final metrics) and, before a summary exists, the latest records of
``metrics.jsonl``. So it works the same on a laptop and on a cluster's shared storage.

Status: ``meta.json``'s own ``status`` when it is one of :data:`STATUSES`; meta.json files
written before that vocabulary say ``ok`` (finished) or ``stopped`` (training budget ended
early: interrupted). Without a meta.json, a summary decides (its ``finished`` flag), and
without either the run is ``running`` if a file in it changed in the last
:data:`ACTIVE_S` seconds, else ``interrupted``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from inferact.errors import InferactError

STATUSES = ("running", "finished", "interrupted", "failed")
LEGACY_STATUS = {"ok": "finished", "stopped": "interrupted", "error": "failed"}
MARKERS = ("meta.json", "cell.json", "summary.json")
ACTIVE_S = 600.0
COLUMNS = ("suite", "method", "motion", "seed", "backend", "device", "status", "env_steps", "tracking_score",
           "success", "minutes", "commit", "dirty")


@dataclass
class RunInfo:
    """What one run folder says about itself."""

    path: Path
    row: dict[str, Any]
    """One value per :data:`COLUMNS` (None where the folder does not tell)."""
    config: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    """Latest scalar metrics: the summary's, else the newest eval / window record's."""


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _read_jsonl(path: Path) -> list[dict]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        try:
            rec = json.loads(line)
        except ValueError:
            continue  # a line cut short by a crash
        if isinstance(rec, dict):
            out.append(rec)
    return out


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as ``{"a.b.c": leaf}`` (lists stay leaves)."""
    if not isinstance(tree, dict):
        return {prefix: tree} if prefix else {}
    out = {}
    for k, v in tree.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        out.update(flatten(v, key) if isinstance(v, dict) else {key: v})
    return out


def _scalars(record: Any) -> dict[str, Any]:
    if not isinstance(record, dict):
        return {}
    return {k: v for k, v in record.items() if isinstance(v, (int, float, str, bool)) or v is None}


def _first(d: dict, *keys: str) -> Any:
    for k in keys:
        if d.get(k) is not None:
            return d[k]
    return None


def find_runs(root: Path) -> list[Path]:
    """Run folders under ``root`` (``root`` itself if it is one), in path order."""
    root = Path(root)
    if not root.is_dir():
        raise InferactError(f"{root} is not a folder; pass the root of your run folders (default runs/)")
    found = []

    def walk(d: Path) -> None:
        if any((d / m).is_file() for m in MARKERS):
            found.append(d)
            return
        try:
            children = sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith("."))
        except OSError:
            return
        for c in children:
            walk(c)

    walk(root)
    return found


def _latest_metrics(run: Path) -> dict:
    """Newest eval (tracker) or window (layout) record of metrics.jsonl, with the newest env steps."""
    for folder in (run, run / "tracker"):
        records = _read_jsonl(folder / "metrics.jsonl")
        if not records:
            continue
        out = {}
        for rec in records:
            if rec.get("kind") in ("eval", "window"):
                out = {k: (sum(v.values()) / len(v) if isinstance(v, dict) and v and
                           all(isinstance(x, (int, float)) for x in v.values()) else v)
                       for k, v in rec.items() if k not in ("clips", "kind")}
        steps = [r["env_steps"] for r in records if isinstance(r.get("env_steps"), (int, float))]
        if steps:
            out["env_steps"] = max(steps)
        train_s = [r["train_seconds"] for r in records if isinstance(r.get("train_seconds"), (int, float))]
        if train_s:
            out.setdefault("train_minutes", max(train_s) / 60.0)
        return _scalars(out)
    return {}


def _newest_mtime(run: Path) -> float:
    newest = 0.0
    for p in run.rglob("*"):
        try:
            newest = max(newest, p.stat().st_mtime)
        except OSError:
            pass
    return newest


def run_status(run: Path, meta: dict, summary: Any) -> str:
    """running / finished / interrupted / failed (see the module docstring)."""
    status = meta.get("status")
    if status in STATUSES:
        return status
    if status in LEGACY_STATUS:
        return LEGACY_STATUS[status]
    if isinstance(summary, list):
        return "finished"
    if isinstance(summary, dict):
        return "finished" if summary.get("finished", True) is not False else "interrupted"
    return "running" if time.time() - _newest_mtime(run) < ACTIVE_S else "interrupted"


def _path_parts(run: Path, root: Path) -> dict[str, Any]:
    """suite / method / motion / seed from ``<root>/<suite>/<method>/<motion>/s<seed>``."""
    try:
        parts = run.resolve().relative_to(root.resolve()).parts
    except ValueError:
        parts = ()
    if len(parts) >= 4 and parts[-1].startswith("s") and parts[-1][1:].isdigit():
        return {"suite": parts[-4], "method": parts[-3], "motion": parts[-2], "seed": int(parts[-1][1:])}
    return {}


def read_run(run: Path, root: Path | None = None) -> RunInfo:
    """Everything the index knows about one run folder."""
    run = Path(run)
    if not run.is_dir():
        raise InferactError(f"{run} is not a folder; pass a run folder (see `inferact runs list`)")
    if not any((run / m).is_file() for m in MARKERS + ("config.json",)):
        raise InferactError(f"{run} is not a run folder (no meta.json, config.json or summary.json); "
                            "see `inferact runs list` for the run folders")
    meta = _read_json(run / "meta.json") or {}
    config = _read_json(run / "config.json") or _read_json(run / "tracker" / "config.json") or {}
    cell = _read_json(run / "cell.json") or {}
    summary = _read_json(run / "summary.json")
    metrics = _scalars(summary) if isinstance(summary, dict) else {}
    if isinstance(summary, list):
        metrics = {"records": len(summary)}
    if not metrics:
        metrics = _scalars(_read_json(run / "summon.json")) or _latest_metrics(run)
    segments = meta.get("segments") or []
    git = meta.get("git") or {}
    last = segments[-1] if segments else {}
    parts = _path_parts(run, Path(root) if root is not None else run.parent)
    flat = flatten(config)
    motions = config.get("motions") or flat.get("motion")
    row = {
        "suite": parts.get("suite") or cell.get("suite"),
        "method": parts.get("method") or cell.get("method") or config.get("variant") or metrics.get("method"),
        "motion": parts.get("motion") or metrics.get("motion") or ("+".join(map(str, motions)) if isinstance(motions, list) else motions),
        "seed": parts.get("seed", _first(config, "seed")),
        "backend": _first(flat, "env.backend", "backend", "sim.backend"),
        "device": _first(meta, "device") or metrics.get("device"),
        "status": run_status(run, meta, summary),
        "env_steps": metrics.get("env_steps"),
        "tracking_score": metrics.get("tracking_score"),
        "success": _first(metrics, "success", "success_rate"),
        "minutes": _first(metrics, "train_minutes", "minutes"),
        "commit": last.get("commit") or git.get("commit") or metrics.get("commit"),
        "dirty": last.get("dirty") if "dirty" in last else git.get("dirty"),
    }
    return RunInfo(run, row, config, meta, metrics)


def parse_where(items: list[str] | None) -> list[tuple[str, str]]:
    out = []
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InferactError(f"--where {item!r}: write KEY=VALUE, e.g. method=inferact or ppo.num_envs=8")
        out.append((key, value))
    return out


def _text(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)


def matches(info: RunInfo, where: list[tuple[str, str]]) -> bool:
    """Every KEY=VALUE holds: KEY is a column or a dotted config key; values compare as printed."""
    flat = flatten(info.config)
    for key, value in where:
        have = info.row[key] if key in info.row else flat.get(key)
        if key == "commit" and have:
            if not str(have).startswith(value):
                return False
        elif _text(have) != value and str(have) != value:
            return False
    return True


def index(root: Path, where: list[tuple[str, str]] | None = None) -> list[RunInfo]:
    """Every run under ``root`` passing ``where``, sorted by suite, method, motion, seed, path."""
    root = Path(root)
    runs = [read_run(p, root) for p in find_runs(root)]
    where = where or []
    for key, _ in where:
        if key not in COLUMNS and not any(key in flatten(r.config) for r in runs):
            raise InferactError(f"--where {key}: not a column ({', '.join(COLUMNS)}) nor a config key of any run here")
    runs = [r for r in runs if matches(r, where)]
    return sorted(runs, key=lambda r: tuple(_text(r.row[c]) for c in ("suite", "method", "motion")) +
                  (r.row["seed"] if isinstance(r.row["seed"], int) else -1, str(r.path)))


def format_table(runs: list[RunInfo], root: Path) -> str:
    """One aligned row per run."""
    header = ("run",) + COLUMNS
    rows = []
    for r in runs:
        try:
            rel = str(r.path.resolve().relative_to(Path(root).resolve())) or "."
        except ValueError:
            rel = str(r.path)
        vals = dict(r.row, commit=(r.row["commit"] or "")[:8] or None)
        rows.append((rel,) + tuple(_text(vals[c]) for c in COLUMNS))
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in rows]
    return "\n".join(line.rstrip() for line in lines)


def format_show(info: RunInfo) -> str:
    """Config, provenance segments and latest metrics of one run."""
    lines = [f"run: {info.path}", f"status: {info.row['status']}"]
    for c in ("suite", "method", "motion", "seed", "backend", "device"):
        if info.row[c] is not None:
            lines.append(f"{c}: {_text(info.row[c])}")
    lines.append("config:")
    lines += [f"  {k} = {json.dumps(v)}" for k, v in flatten(info.config).items()] or ["  (no config.json)"]
    lines.append("segments:")
    segments = info.meta.get("segments")
    if not segments and info.meta:  # meta.json from before segments: its one invocation
        git = info.meta.get("git") or {}
        segments = [{"start": info.meta.get("start_time"), "end": info.meta.get("end_time"), "status": info.row["status"],
                     "commit": git.get("commit"), "dirty": git.get("dirty"), "command": info.meta.get("argv")}]
    for s in segments or []:
        command = s.get("command")
        command = " ".join(map(str, command)) if isinstance(command, list) else _text(command)
        lines.append(f"  {_text(s.get('start'))} -> {_text(s.get('end'))}  {_text(s.get('status'))}  "
                     f"commit {(s.get('commit') or '-')[:8]}{' (dirty)' if s.get('dirty') else ''}  {command}")
    if not segments:
        lines.append("  (no meta.json)")
    lines.append("metrics:")
    lines += [f"  {k} = {_text(v)}" for k, v in info.metrics.items()] or ["  (none yet)"]
    return "\n".join(lines)


def diff(a: RunInfo, b: RunInfo) -> dict[str, Any]:
    """Config keys that differ (``[a, b]``, None where absent) and metric deltas (numbers both runs have)."""
    fa, fb = flatten(a.config), flatten(b.config)
    config = {k: [fa.get(k), fb.get(k)] for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}
    metrics = {}
    for k in a.metrics:
        va, vb = a.metrics.get(k), b.metrics.get(k)
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(va, bool) and not isinstance(vb, bool):
            metrics[k] = {"a": va, "b": vb, "delta": vb - va}
    return {"a": str(a.path), "b": str(b.path), "config": config, "metrics": metrics}


def format_diff(d: dict) -> str:
    lines = [f"A: {d['a']}", f"B: {d['b']}", "config (A -> B):"]
    lines += [f"  {k}: {json.dumps(a)} -> {json.dumps(b)}" for k, (a, b) in d["config"].items()] or ["  (same)"]
    lines.append("metrics (B - A):")
    lines += [f"  {k}: {_text(m['a'])} -> {_text(m['b'])} ({m['delta']:+.4g})" for k, m in d["metrics"].items()] or ["  (none in common)"]
    return "\n".join(lines)
