"""Results are the suite's memory: a finished cell is published into ``results/`` and restored from there.

Run folders live under ``runs/``, which git ignores and a new machine does not have. So every cell of a suite
that finished, or stopped at its ``--minutes`` budget, is published into
``<results>/<motion>/<method>/s<seed>/`` (``results/table1_cpu/`` for the cpu preset, ``results/table1_paper/`` for
paper), small enough to commit:

``record.json``         the cell's numbers and provenance: method, motion, seed, preset, its portable identity
                        (below), the command as run, the commit of every segment, the machine (each call's CPU and
                        accelerator: ``device`` of the call that wrote the summary, e.g. ``gpu:NVIDIA H100 80GB HBM3
                        (x1)``, and ``devices``, every call's), train minutes,
                        env steps, tracking score, success, contact rate, placements, non-collision, finished, date;
``layout.json``         the layout it ran among (per slot: object, x, y, yaw);
``learning_curve.csv``  tracking score and success vs env steps and training minutes (+ ``.png``), physics cells;
``run/``                a slim copy of the run folder that re-evaluates, renders and exports it: every small JSON /
                        CSV / JSONL file and the latest checkpoint, slimmed (the policy, the observation normaliser,
                        the step and the extras; :func:`inferact.rl.checkpoint.write_slim_checkpoint`); or, for a
                        cell stopped at its ``--minutes`` budget and published ``trainable`` (``suite --trainable``),
                        the latest checkpoint whole but for its envs' state
                        (:func:`inferact.rl.checkpoint.write_trainable_checkpoint`, about 4x larger), from which
                        ``suite --extend`` continues the cell on any machine.

Never copied: logs, images, videos, recordings, trajectories and TensorBoard events (some of them draw the licensed
motion data, which must never be committed), nor the older checkpoints.

A suite whose cell has a published record of the same configuration restores ``run/`` into the cell's run folder
instead of training it, and leaves ``published.json`` there: the marker :func:`inferact.harness.suites.check_cell`
takes for "done". A cell's run folder that holds a run of its own is never replaced (on the machine that trained
it, the full run stays authoritative and resumes as before). A slim published checkpoint cannot continue training,
so a cell published with one stays at its budget wherever it is restored. A trainable one is restored as published
too, unless the suite is asked to ``--extend``: then it is restored as a run of the cell's own (no marker), which the
suite resumes for ``--minutes`` more and publishes again, every segment's commit, machine and minutes in its record.
A continuation starts on freshly reset envs (their state holds the clip's reference poses and is never published);
every schedule counts env steps, so otherwise it follows the run one longer budget would have given. A run folder
of the cell's own that is behind its published record (fewer env steps: the record was extended elsewhere) is moved
aside (``s<seed>.behind_<steps>``) and the record used instead, so an older copy is never trained on or published back.

Identities are compared machine-independently (:func:`portable_identity`): the clips' paths, the suite root and the
cell's own ``--out`` differ between machines and suites, the rest of the command does not; so the ablation's
``full`` cell reuses Table 1's ``inferact`` cell when their commands are otherwise equal. Nothing here imports JAX
until a checkpoint is slimmed or a curve drawn.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
from pathlib import Path

from inferact.errors import InferactError
from inferact.runs.atomic import TMP_MARK, atomic_write_json
from inferact.runs.legacy_keys import drop_legacy_defaults

MARKER = "published.json"
"""Left in a restored run folder: the published record's portable identity (the cell counts as done while it is
the cell's configuration) and the hash of the record it came from (a record published again is restored again)."""
RECORD = "record.json"
RUN = "run"
COPIED_SUFFIXES = (".json", ".jsonl", ".csv")
"""The only files a published run copy holds (besides its slim checkpoint): small text, no motion data."""
LOCAL_ONLY = frozenset({"media.json", MARKER})
"""Small files that describe this machine's copy only (media not published; the restore marker)."""
SKIPPED_DIRS = frozenset({"tensorboard", "checkpoints", "layout_checkpoints", "export", "compare"})
"""Folders never copied as they are: events, full checkpoints (the latest goes slim), exported motion."""
MATCH, DIFFERS, NONE = "match", "differs", "none"
NOT_COMPARED = ("suite", "method")
"""Identity keys that name the cell rather than define its run (with the command's ``--out`` value)."""


# ---- identities ---------------------------------------------------------------------------------------------------

def _root_forms(root: Path) -> list[str]:
    """The spellings of the suite root that paths in a run may start with, longest first."""
    forms = {str(Path(root)), str(Path(root).resolve())}
    return sorted((f for f in forms if f not in ("", ".")), key=len, reverse=True)


def _portable_str(text: str, motions: dict[str, str], roots: list[str]) -> str:
    if text in motions:
        return motions[text]
    for form in roots:
        if text == form or text.startswith(form + os.sep):
            return "<root>" + text[len(form):]
    return text


def _local_str(text: str, motions: dict[str, str], root: Path) -> str:
    if text in motions:
        return motions[text]
    if text == "<root>" or text.startswith("<root>/"):
        return str(root) + text[len("<root>"):]
    return text


def _walk(value, fn):
    if isinstance(value, str):
        return fn(value)
    if isinstance(value, list):
        return [_walk(v, fn) for v in value]
    if isinstance(value, dict):
        return {k: _walk(v, fn) for k, v in value.items()}
    return value


def _motion_placeholders(identity: dict) -> dict[str, str]:
    """Local motion path -> ``<motion:STEM>`` for the files a cell's identity hashes (its clip, or the procedural .npz)."""
    return {path: f"<motion:{Path(path).stem}>" for path in identity.get("inputs") or {}}


def to_portable(value, identity: dict, root: Path):
    """JSON data with the cell's motion paths as ``<motion:STEM>`` and paths under ``root`` as ``<root>/...``."""
    motions, roots = _motion_placeholders(identity), _root_forms(root)
    return _walk(value, lambda s: _portable_str(s, motions, roots))


def to_local(value, identity: dict, root: Path):
    """The inverse of :func:`to_portable` on this machine (``identity``: the local cell's)."""
    motions = {v: k for k, v in _motion_placeholders(identity).items()}
    return _walk(value, lambda s: _local_str(s, motions, Path(root)))


def portable_identity(identity: dict, root: Path) -> dict:
    """A cell's identity (:meth:`inferact.harness.suites.Cell.identity`) made machine-independent: motion file
    paths as ``<motion:STEM>``, paths under the suite root as ``<root>/...``, inputs keyed by file stem."""
    out = to_portable({k: v for k, v in identity.items() if k != "inputs"}, identity, root)
    if identity.get("inputs"):
        out["inputs"] = {Path(path).stem: digest for path, digest in identity["inputs"].items()}
    return out


def comparable(portable: dict) -> dict:
    """What two portable identities must share to be the same run: all but :data:`NOT_COMPARED` and ``--out``."""
    command = list(portable.get("command") or [])
    if "--out" in command:
        i = command.index("--out")
        del command[i:i + 2]
    return {**{k: v for k, v in portable.items() if k not in NOT_COMPARED}, "command": command}


def cell_root(cell) -> Path:
    """The suite root of a cell (its run folder is ``<root>/<suite>/<method>/<motion>/s<seed>``)."""
    return cell.run_dir.parents[3]


def cell_portable(cell, root: Path | None = None) -> dict:
    return portable_identity(cell.identity(), cell_root(cell) if root is None else root)


# ---- configurations -----------------------------------------------------------------------------------------------
# The command does not say everything: a changed default (an env setting, a preset's step size) changes the run
# while the command stays the same. So a record also holds the digest of the run's resolved configuration, and a
# cell reuses it only while the code would run the cell's command with the same configuration.

DERIVED_CONFIG_KEYS = (("ppo", "max_train_seconds"), ("ppo", "network", "action_bias_init"), ("env", "threads"))
"""Config fields that do not define the run: the wall-time budget, the pose bias the setup derives from the clips,
the native backend's thread count (the machine's cores)."""
_CONFIGS: dict[tuple, dict] = {}


def config_digest(config: dict) -> str:
    """sha256 of a run's config without :data:`DERIVED_CONFIG_KEYS` (nor the legacy-default fields of
    :mod:`inferact.runs.legacy_keys` at their old values), motion paths as file stems and the layout file
    (a SUMMON run folder's path) and the recorded run kind left out, the physics in the flat form of runs from before
    ``env.physics`` (:func:`inferact.sim.config.flat_physics`), so moving them changed no record's digest."""
    import hashlib

    from inferact.runs.run_kind import without_kind
    from inferact.sim.config import flat_physics

    d = json.loads(json.dumps(without_kind(config)))
    if isinstance(d.get("env"), dict):
        d["env"] = flat_physics(d["env"])
    for keys in DERIVED_CONFIG_KEYS:
        node = d
        for k in keys[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(keys[-1], None)
    drop_legacy_defaults(d)
    d["motions"] = [Path(str(m)).stem for m in d.get("motions") or []]
    if isinstance(d.get("layout"), str) and d["layout"] not in ("auto", "none"):
        d["layout"] = "<layout file>"
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def run_config_path(cell, run_dir: Path | None = None) -> Path:
    """The run's resolved config: ``tracker/config.json`` of a SUMMON-in-physics run, else ``config.json``."""
    d = cell.run_dir if run_dir is None else run_dir
    return d / "tracker" / "config.json" if cell.method.kind == "summon_physics" else d / "config.json"


def current_config(cell) -> dict | None:
    """The resolved configuration this code runs the cell's command with, as ``config.json`` holds it (None for
    kinematic SUMMON, which has none; memoised per command). Built as the CLI builds it, without loading motions."""
    if cell.method.kind == "summon":
        return None
    key = tuple(cell.command)
    if key not in _CONFIGS:
        from inferact.runs.overrides import config_to_dict

        args = _parse_cell_command(list(cell.command[cell._program_args():]))
        if cell.method.kind == "layout":
            from inferact.layout.cli import build_config
            config = build_config(args)
        else:
            from baselines.summon.physics import track_args
            from inferact.track.track_cli import build_config
            config = build_config(track_args(args, Path(args.layout or ".") / "layout.json"))
        _CONFIGS[key] = config_to_dict(config)
    return json.loads(json.dumps(_CONFIGS[key]))


def _parse_cell_command(argv: list[str]):
    """A physics cell's command line parsed by the one command group it calls (``layout`` or ``baseline``)."""
    import argparse
    import importlib

    groups = {"layout": "inferact.layout.cli", "baseline": "baselines.summon.cli"}
    if not argv or argv[0] not in groups:
        raise InferactError(f"a suite cell's command starts with one of {', '.join(groups)}, got {argv[:2]}")
    parser = argparse.ArgumentParser(prog="inferact")
    importlib.import_module(groups[argv[0]]).register(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def current_config_digest(cell) -> str | None:
    """:func:`config_digest` of :func:`current_config` (None for kinematic SUMMON)."""
    config = current_config(cell)
    return None if config is None else config_digest(config)


# ---- where a cell stands ------------------------------------------------------------------------------------------

def published_dir(cell, results_dir: Path) -> Path:
    """``<results>/<motion>/<method>/s<seed>``: where ``cell`` is published."""
    return Path(results_dir) / cell.motion.name / cell.method.name / f"s{cell.seed}"


def _read(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _record_matches(folder: Path, wanted: dict, digest: str | None) -> bool:
    record = _read(folder / RECORD)
    return bool(record) and isinstance(record.get("identity"), dict) and comparable(record["identity"]) == wanted \
        and record.get("config_digest") == digest and (folder / RUN).is_dir()


def matching_record(cell, root: Path, results_dir: Path) -> Path | None:
    """The published folder whose record is this cell's run: its own, else a sibling method's of the same motion
    and seed (the ablation's ``full`` and Table 1's ``inferact``); None when there is none."""
    wanted, digest = comparable(cell_portable(cell, root)), current_config_digest(cell)
    own = published_dir(cell, results_dir)
    if _record_matches(own, wanted, digest):
        return own
    motion = Path(results_dir) / cell.motion.name
    for method in sorted(motion.iterdir()) if motion.is_dir() else ():
        other = method / f"s{cell.seed}"
        if other != own and _record_matches(other, wanted, digest):
            return other
    return None


def published_state(cell, root: Path, results_dir: Path) -> str:
    """'match' (a published record is this cell's run), 'differs' (its record is of another configuration) or 'none'."""
    if matching_record(cell, root, results_dir) is not None:
        return MATCH
    return DIFFERS if (published_dir(cell, results_dir) / RECORD).is_file() else NONE


def superseded_note(cell, root: Path, results_dir: Path) -> str | None:
    """For a cell whose own published record is of another configuration: one line naming that record's code and
    numbers (kept for reference, not counted in the table until the cell is rerun); None otherwise."""
    if published_state(cell, root, results_dir) != DIFFERS:
        return None
    record = _read(published_dir(cell, results_dir) / RECORD) or {}
    commit = (record.get("commits") or [record.get("commit") or "?"])[-1] or "?"
    numbers = [f"{name} {record[key]:.3f}" for key, name in (("tracking_score", "tracking"), ("success", "success"))
               if isinstance(record.get(key), (int, float))]
    if isinstance(record.get("env_steps"), (int, float)):
        numbers.append(f"{record['env_steps'] / 1e6:.2f}M env steps")
    return (f"published under an earlier configuration (code {str(commit)[:7]}" + (": " + ", ".join(numbers) if numbers else "")
            + "); not counted until rerun")


def local_env_steps(cell) -> int | None:
    """Env steps of the latest checkpoint in the cell's run folder (beside its resolved config; None without one)."""
    from inferact.rl import checkpoint as ckpt

    folder = run_config_path(cell).parent / "checkpoints"
    latest = ckpt.latest_checkpoint(folder) if folder.is_dir() else None
    return None if latest is None else int((_read(latest / "manifest.json") or {}).get("env_steps") or 0)


def is_restored(cell) -> bool:
    """Whether the cell's run folder is a restored published run of the cell's current configuration."""
    marker = _read(cell.run_dir / MARKER)
    return bool(marker) and isinstance(marker.get("identity"), dict) \
        and comparable(marker["identity"]) == comparable(cell_portable(cell)) \
        and marker.get("config_digest") == current_config_digest(cell)


def clear_restored(cell) -> bool:
    """Delete the cell's run folder when it is a restored copy of another configuration (nothing is lost: the
    copy came from a published record), so the cell trains afresh; True when it did."""
    if not (cell.run_dir / MARKER).is_file() or is_restored(cell):
        return False
    doomed = cell.run_dir.with_name(f".{cell.run_dir.name}{TMP_MARK}del{os.getpid()}")
    os.replace(cell.run_dir, doomed)
    shutil.rmtree(doomed, ignore_errors=True)
    return True


def holds_own_run(cell) -> bool:
    """Whether the cell's run folder holds a run trained here (a summary or a checkpoint, not a restored copy)."""
    d = cell.run_dir
    if not d.is_dir() or (d / MARKER).is_file():
        return False
    return cell.summary_path.is_file() or any(d.glob("checkpoints/ckpt_*")) or any(d.glob("tracker/checkpoints/ckpt_*"))


# ---- publishing ---------------------------------------------------------------------------------------------------

def _slots(layout: dict | None) -> list[dict]:
    return [{k: s.get(k) for k in ("object", "x", "y", "yaw")} for s in (layout or {}).get("slots") or [] if s.get("object")]


def _layout_of(cell, run_dir: Path, summary: dict) -> dict:
    """The layout the cell's run was scored among, in the layout-file format."""
    kind = cell.method.kind
    if kind == "summon_physics":
        tracker = _read(run_dir / "tracker" / "summary.json") or {}
        clip = next((c for c in tracker.get("clips") or [] if c.get("motion") == cell.motion.name), None)
        if clip and clip.get("layout"):
            return clip["layout"]
        found = _read(run_dir / "summon" / "layout.json")
        if found:
            return found
        placement = summary.get("placement")
        return {"slots": [{"object": summary.get("object"), "x": placement[0], "y": placement[1], "yaw": placement[2]}]
                          if summary.get("object") and placement else []}
    if kind == "layout":
        return _read(run_dir / "layouts" / f"{cell.motion.name}.json") or _read(run_dir / "layout.json") or {"slots": []}
    return _read(run_dir / "layout.json") or {"slots": []}


def _date(meta: dict, summary_path: Path) -> str:
    stamp = meta.get("end_time") or meta.get("start_time")
    if stamp:
        return str(stamp)[:10]
    return _dt.datetime.fromtimestamp(summary_path.stat().st_mtime, _dt.timezone.utc).date().isoformat()


def _option(command, flag: str):
    command = list(command)
    return command[command.index(flag) + 1] if flag in command and command.index(flag) + 1 < len(command) else None


def cell_record(cell, root: Path, layout: dict) -> dict:
    """``record.json`` of a cell whose run folder holds its summary (see the module docstring)."""
    from inferact.harness.table import record_from_summary
    from inferact.runs.run_dir import segment_commits, segment_devices, segment_machines

    run_dir, identity = cell.run_dir, cell.identity()
    summary = _read(cell.summary_path)
    if summary is None:
        raise InferactError(f"{cell.summary_path} is missing or not JSON; {cell.name} has nothing to publish")
    meta = _read(run_dir / "meta.json") or {}
    kind = cell.method.kind
    row = record_from_summary(cell.method.name, kind, cell.motion.name, cell.seed, summary)
    per_motion = summary
    if kind == "layout" and summary.get("records"):
        per_motion = next((r for r in summary["records"] if r.get("motion") == cell.motion.name), summary["records"][0])
    argv = meta.get("argv")
    command = ["inferact", *to_portable(list(argv[1:]), identity, root)] if argv else \
        ["inferact", *portable_identity(identity, root)["command"]]
    return {
        "method": cell.method.name, "motion": cell.motion.name, "seed": cell.seed, "suite": cell.suite,
        "preset": _option(cell.command, "--preset"),
        "identity": portable_identity(identity, root),
        "config_digest": _run_config_digest(cell),
        "command": command,
        "commits": segment_commits(meta) or [c for c in (summary.get("commit"),) if c],
        "machine": {"machines": segment_machines(meta), "backend": meta.get("backend"), "threads": meta.get("threads"),
                    "device": summary.get("device") or meta.get("device"), "devices": segment_devices(meta)},
        "train_minutes": per_motion.get("train_minutes"),
        "env_steps": summary.get("env_steps"),
        "tracking_score": row.tracking_score,
        "success": row.success,
        "contact_rate": per_motion.get("contact_rate"),
        "placements": _slots(layout),
        "placement_error": row.placement_error,
        "non_collision": summary.get("non_collision"),
        "finished": kind == "summon" or summary.get("finished", True) is not False,
        "date": _date(meta, cell.summary_path),
    }


def _run_config_digest(cell) -> str | None:
    """The digest of the configuration the cell's run folder says it ran (None for kinematic SUMMON)."""
    if cell.method.kind == "summon":
        return None
    config = _read(run_config_path(cell))
    if config is None:
        raise InferactError(f"{run_config_path(cell)} is missing or not JSON; {cell.name} cannot be published without it")
    return config_digest(config)


def layout_evals(run_dir: Path) -> list[dict]:
    """A layout run's curve points (the ``eval`` records :mod:`inferact.harness.curves` reads, plus the final
    summary) as tracker evaluation records: env steps from the iteration, minutes from the window records."""
    import numpy as np

    config = _read(run_dir / "config.json") or {}
    ppo = config.get("ppo") or {}
    per_iteration = int(ppo.get("num_envs", 0)) * int(ppo.get("unroll_length", 0))
    records = []
    path = run_dir / "metrics.jsonl"
    for line in path.read_text().splitlines() if path.is_file() else ():
        if line.strip():
            records.append(json.loads(line))
    windows = sorted((int(r["iteration"]), float(r["train_seconds"])) for r in records
                     if r.get("kind") == "window" and "train_seconds" in r)
    evals = []
    for r in records:
        if r.get("kind") != "eval":
            continue
        it = int(r["iteration"])
        seconds = float(np.interp(it, *zip(*windows))) if windows else 0.0
        evals.append({"env_steps": it * per_iteration, "train_seconds": seconds,
                      "clips": [{"motion": m, "tracking_score": float(v), "success_rate": float((r.get("success") or {}).get(m, 0.0))}
                                for m, v in r["tracking_score"].items()]})
    summary = _read(run_dir / "summary.json") or {}
    if summary.get("records") and (not evals or summary.get("env_steps", 0) > evals[-1]["env_steps"]):
        evals.append({"env_steps": int(summary.get("env_steps") or 0),
                      "train_seconds": 60.0 * float(summary["records"][0].get("train_minutes") or 0.0),
                      "clips": [{"motion": r["motion"], "tracking_score": float(r["tracking_score"]),
                                 "success_rate": float(r["success"])} for r in summary["records"]]})
    return evals


def write_layout_curve(run_dir: Path, out_dir: Path) -> Path:
    """``learning_curve.csv`` / ``.png`` of a layout run folder from :func:`layout_evals`, captioned with the run's
    own command(s), commit(s) and device."""
    from inferact.runs.run_dir import run_caption
    from inferact.track.tracker import write_eval_curve

    return write_eval_curve(layout_evals(run_dir), out_dir, run_caption(run_dir))


def write_curve(cell, out_dir: Path) -> Path | None:
    """``learning_curve.csv`` / ``.png`` of a physics cell into ``out_dir`` (None for kinematic SUMMON)."""
    if not cell.method.physics:
        return None
    from inferact.runs.run_dir import run_caption
    from inferact.track.tracker import write_learning_curve

    if cell.method.kind == "layout":
        return write_layout_curve(cell.run_dir, out_dir)
    tracker = cell.run_dir / "tracker" if (cell.run_dir / "tracker").is_dir() else cell.run_dir
    # the cell's own command (SUMMON in physics: not its inner tracker's)
    return write_learning_curve(tracker, out_dir=out_dir, caption=run_caption(cell.run_dir))


def copy_run(cell, root: Path, dest: Path, trainable: bool = False) -> Path:
    """The slim copy of the cell's run folder (see the module docstring) at ``dest``; JSON files made portable.
    ``trainable``: its latest checkpoint keeps critic and optimiser (:func:`~inferact.rl.checkpoint.write_trainable_checkpoint`)."""
    src, identity = cell.run_dir, cell.identity()
    for top, dirs, files in os.walk(src):
        here = Path(top)
        rel = here.relative_to(src)
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED_DIRS and TMP_MARK not in d and not d.startswith("."))
        for name in sorted(files):
            path = here / name
            if path.suffix not in COPIED_SUFFIXES or name in LOCAL_ONLY or TMP_MARK in name or name.startswith("."):
                continue
            out = dest / rel / name
            out.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix == ".json":
                data = _read(path)
                if data is None:
                    raise InferactError(f"{path} is not valid JSON; {cell.name} cannot be published until it is repaired")
                portable = portable_identity(data, root) if path == src / "cell.json" else to_portable(data, identity, root)
                out.write_text(json.dumps(portable, indent=2) + "\n", encoding="utf-8")
            else:
                shutil.copyfile(path, out)
        if (here / "checkpoints").is_dir():
            from inferact.rl import checkpoint as ckpt

            latest = ckpt.latest_checkpoint(here / "checkpoints")
            if latest is not None:
                (dest / rel / "checkpoints").mkdir(parents=True, exist_ok=True)
                if trainable:
                    ckpt.write_trainable_checkpoint(ckpt.check_trainable(latest), dest / rel / "checkpoints" / latest.name)
                else:
                    ckpt.write_slim_checkpoint(latest, dest / rel / "checkpoints" / latest.name)
    return dest


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _replace_dir(tmp: Path, dest: Path) -> None:
    """Put the complete folder ``tmp`` at ``dest``: the old one is renamed away first, then deleted."""
    old = dest.with_name(f".{dest.name}{TMP_MARK}old{os.getpid()}")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        os.replace(dest, old)
    os.replace(tmp, dest)
    shutil.rmtree(old, ignore_errors=True)


def _temporary_dir(dest: Path) -> Path:
    tmp = dest.with_name(f".{dest.name}{TMP_MARK}{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    return tmp


def publish_cell(cell, root: Path, results_dir: Path, trainable: bool = False) -> Path:
    """Publish a finished or budget-stopped cell's run folder into ``<results>/<motion>/<method>/s<seed>/``.

    ``trainable``: a budget-stopped physics cell keeps a checkpoint that training continues from (``suite
    --extend``); a finished one, which has nothing left to train, is published slim either way. The folder is built
    under a temporary sibling name and then replaces the old one, so a reader never sees a half-published cell;
    returns its path."""
    if not cell.summary_path.is_file():
        raise InferactError(f"{cell.name} has no {cell.summary_path.name}; only a finished (or budget-stopped) run is published")
    dest = published_dir(cell, results_dir)
    tmp = _temporary_dir(dest)
    try:
        layout = _layout_of(cell, cell.run_dir, _read(cell.summary_path) or {})
        record = cell_record(cell, root, layout)
        record["trainable"] = bool(trainable and cell.method.physics and not record["finished"])
        copy_run(cell, root, tmp / RUN, trainable=record["trainable"])
        atomic_write_json(tmp / "layout.json", {"slots": _slots(layout)})
        write_curve(cell, tmp)
        atomic_write_json(tmp / RECORD, record)  # last, as every summary: a folder with it is complete
        _replace_dir(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def copy_run_local(source: Path, dest: Path, identity: dict, root: Path) -> None:
    """Copy a published ``run/`` tree into ``dest`` with the paths in its JSON files made local (:func:`to_local`)."""
    for path in sorted(Path(source).rglob("*")):
        if not path.is_file():
            continue
        out = Path(dest) / path.relative_to(source)
        out.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
            out.write_text(json.dumps(to_local(data, identity, root), indent=2) + "\n", encoding="utf-8")
        else:
            shutil.copyfile(path, out)


def restore_cell(cell, root: Path, results_dir: Path, to_continue: bool = False) -> Path:
    """Copy the matching published ``run/`` into the cell's run folder (paths made local again), with this
    cell's ``cell.json`` and the :data:`MARKER`; the folder is replaced whole. Returns the record folder used.
    ``to_continue`` (a trainable record, see :func:`restore_published`): no marker, so the folder is a run of the cell's
    own, which the suite resumes and publishes again."""
    source = matching_record(cell, root, results_dir)
    if source is None:
        raise InferactError(f"{cell.name} has no published record of its configuration in {results_dir}")
    identity = cell.identity()
    dest = cell.run_dir
    tmp = _temporary_dir(dest)
    try:
        copy_run_local(source / RUN, tmp, identity, root)
        atomic_write_json(tmp / "cell.json", identity)
        record = _read(source / RECORD) or {}
        if not to_continue:
            atomic_write_json(tmp / MARKER, {"identity": record.get("identity"), "config_digest": record.get("config_digest"),
                                             "restored_as": cell.name,
                                             "source": str(source), "record_sha256": _sha256(source / RECORD)})
        _replace_dir(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return source


# ---- the suite's two steps --------------------------------------------------------------------------------------

def restore_published(cells, root: Path, results_dir: Path, training: bool = True, extend: bool = False) -> list:
    """Before any run: restore every cell that has no run of its own here and a published record of its
    configuration (again when the record changed since it was restored); report a record of another configuration.
    A restored copy of another configuration is removed, so the cell trains afresh. ``extend``: a cell whose own
    record is of its configuration, stopped at its budget and published trainable is restored as a run of its own
    instead (a restored copy of it replaced), which the suite then trains further. Returns the cells restored."""
    restored = []
    for cell in cells:
        source = matching_record(cell, root, results_dir)
        record = (_read(source / RECORD) or {}) if source is not None else {}
        published_steps = int(record.get("env_steps") or 0)
        if holds_own_run(cell):
            here = local_env_steps(cell)
            if source is None or here is None or here >= published_steps:
                continue  # the machine that trained it keeps its full run (finished, or resumed by the suite)
            # the record went on elsewhere (--extend): this folder is behind it; keep it aside, use the record
            aside = cell.run_dir.with_name(f"{cell.run_dir.name}.behind_{here}")
            shutil.rmtree(aside, ignore_errors=True)
            os.replace(cell.run_dir, aside)
            print(f"{cell.name}: its published record is ahead of this folder's run ({published_steps / 1e6:.2f}M "
                  f"against {here / 1e6:.2f}M env steps); that run is moved to {aside}")
        if source is not None and extend and cell.method.physics and record.get("finished") is False:
            if source != published_dir(cell, results_dir):
                print(f"{cell.name}: reuses {source.parent.name}'s published record; extend that cell instead (suite table1 "
                      f"--methods {source.parent.name} --extend), and this one follows its record; restored at its budget")
            elif record.get("trainable") is True:
                restore_cell(cell, root, results_dir, to_continue=True)
                print(f"{cell.name}: continues from its published checkpoint ({published_steps / 1e6:.2f}M "
                      f"env steps, {record.get('train_minutes') or 0:.1f} min so far)")
                restored.append(cell)
                continue
            else:
                print(f"{cell.name}: cannot continue (published with an evaluation-only checkpoint; publish it with "
                      "--trainable from the machine that trained it, or train it afresh); restored at its budget")
        if source is not None:
            marker = _read(cell.run_dir / MARKER) or {}
            if not is_restored(cell) or marker.get("record_sha256") != _sha256(source / RECORD):
                restore_cell(cell, root, results_dir)
                restored.append(cell)
            continue
        if extend and cell.method.physics and published_state(cell, root, results_dir) == DIFFERS:
            # training it afresh would publish a short new run over the record it was asked to extend
            raise InferactError(f"{cell.name} was {superseded_note(cell, root, results_dir)}, so --extend cannot continue it "
                                "(another backend or a changed default is another configuration); run without --extend to "
                                "train it afresh, or leave it out with --methods")
        if clear_restored(cell):
            print(f"{cell.name}: removed its restored copy of another configuration")
        if published_state(cell, root, results_dir) == DIFFERS:
            print(f"published {cell.name} has another configuration; "
                  + ("it will be trained again" if training else "pending (--no-train)"))
    return restored


def _wants_trainable_copy(cell, root: Path, results_dir: Path) -> bool:
    """A budget-stopped run of the cell's own here whose matching published record holds only a slim checkpoint,
    and whose latest checkpoint is the one its summary and that record describe (not a later, interrupted call's)."""
    own = published_dir(cell, results_dir)
    record = _read(own / RECORD) or {}
    return cell.method.physics and holds_own_run(cell) and published_state(cell, root, results_dir) == MATCH \
        and record.get("finished") is False and record.get("trainable") is not True \
        and local_env_steps(cell) == record.get("env_steps") == (_read(cell.summary_path) or {}).get("env_steps")


def publish_finished(cells, ran: set[str], root: Path, results_dir: Path, is_done,
                     trainable: bool = False) -> list[tuple[str, str]]:
    """After the runs: publish every cell of ``ran`` (names of runs that exited ok) whose run folder has its summary
    (finished, or stopped by ``--minutes``), and every cell finished here before whose record is missing or of
    another configuration; ``trainable``: budget-stopped cells keep a checkpoint to continue from, and one published
    slim before is published again that way. Restored cells are never published back; ``is_done(cell)`` says whether
    a cell's run is done (the suites' check, passed in: this module sits below the suites). Returns (name, error) of
    those that failed."""
    failed = []
    for cell in cells:
        if not cell.summary_path.is_file() or (cell.run_dir / MARKER).is_file():
            continue
        again = trainable and _wants_trainable_copy(cell, root, results_dir)
        if cell.name not in ran and not again and not (is_done(cell) and published_state(cell, root, results_dir) != MATCH):
            continue
        try:
            dest = publish_cell(cell, root, results_dir, trainable=trainable)
        except (InferactError, OSError, ValueError, KeyError) as exc:  # one bad folder does not lose the others
            print(f"publish {cell.name} failed: {exc}")
            failed.append((cell.name, str(exc)))
            continue
        print(f"published {cell.name} -> {dest}")
    return failed
