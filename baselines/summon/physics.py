"""``inferact baseline summon-physics``: SUMMON's layout fixed, the imitation controller trained on it.

The run folder holds ``summon/`` (SUMMON's layout.json and summon.json, unless ``--layout``
names an existing one), ``tracker/`` (an ordinary tracker run: config, metrics, checkpoints,
its own summary), ``summary.json``: the Table 1 record (method ``summon_physics``) with
the tracker's tracking score and success, evaluated as for INFERACT, and ``config.json`` (what the
run is: motion, seed, layout) and ``meta.json`` as every run folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

from inferact.errors import InferactError
from inferact.rl.cpu_stall import warn_if_cpu_stall_risk
from inferact.scene.types import CATEGORIES


def resolve_layout_path(layout: str) -> Path:
    """A SUMMON layout file: the path itself, or ``layout.json`` inside a SUMMON run folder."""
    path = Path(layout)
    if path.is_dir():
        path = path / "layout.json"
    if not path.is_file():
        raise InferactError(f"--layout {layout}: no layout file there; pass a SUMMON run folder or its layout.json")
    return path


def layout_non_collision(motion, layout_path: Path, objects) -> tuple[float | None, list[dict]]:
    """Non-collision score of ``motion`` against the layout file (on the SMPL-dense inflated body, as the
    kinematic row scores it), and its slots as dicts."""
    from baselines.summon.dense_body import dense_non_collision_per_frame
    from inferact.scene.layout_io import load_layout

    layout = load_layout(layout_path, objects=objects)
    by_name = {o.name: o for o in objects}
    placed = [(by_name[s.object], s.placement) for s in layout.slots if s.object is not None]
    slots = [{"object": s.object, "x": s.placement.x, "y": s.placement.y, "yaw": s.placement.yaw} for s in layout.slots if s.object]
    if not placed:
        return None, slots
    return float(dense_non_collision_per_frame(motion.qpos, placed).mean()), slots


def run_summon_stage(motion, objects, category: str | None, out: Path) -> Path:
    """Run kinematic SUMMON on ``motion`` and write ``out/layout.json`` and ``out/summon.json`` (last); returns the layout path.

    A finished stage (summon.json present) of an interrupted run is reused: SUMMON is deterministic.
    """
    from baselines.summon.run import STATUS_OK, run_summon
    from inferact.runs.atomic import atomic_write_json

    path = out / "layout.json"
    if (out / "summon.json").is_file() and path.is_file():
        return path
    result = run_summon(motion, list(objects), category=category)
    if result.status != STATUS_OK:
        raise InferactError(f"SUMMON placed nothing on {motion.name}: {result.message}; summon-physics needs a scene (pick a sit / lie clip)")
    atomic_write_json(path, result.layout_json())
    atomic_write_json(out / "summon.json", result.to_json())
    return path


def physics_record(motion_name: str, slots: list[dict], non_collision: float | None, tracker_summary: dict) -> dict:
    """The Table 1 record of one SUMMON-in-physics run."""
    first = slots[0] if slots else None
    return {
        "motion": motion_name,
        "method": "summon_physics",
        "object": first["object"] if first else None,
        "placement": [first["x"], first["y"], first["yaw"]] if first else None,
        "non_collision": non_collision,
        "success": tracker_summary["success_rate"],
        "tracking_score": tracker_summary["tracking_score"],
        "env_steps": tracker_summary["env_steps"],
        "train_minutes": tracker_summary["train_minutes"],
        "finished": tracker_summary.get("finished"),
        "device": tracker_summary["device"],
        "commit": tracker_summary["commit"],
    }


def track_args(args, layout_path: Path) -> SimpleNamespace:
    """The ``inferact track train`` arguments this run stands for (one clip, SUMMON's layout for it)."""
    return SimpleNamespace(motion=[args.motion], layout=str(layout_path), crop=args.crop, preset=args.preset, seed=args.seed,
                           set=args.set, minutes=args.minutes)


def run_physics_command(args) -> int:
    from inferact.runs.cli_checks import check_output_folder
    from inferact.runs.run_dir import run_folder_lock
    from inferact.motion.spec import check_motion_spec
    from inferact.track.track_cli import build_config

    out = check_output_folder(args.out, "--out")
    check_motion_spec(args.motion)
    layout_path = resolve_layout_path(args.layout) if args.layout else out / "summon" / "layout.json"
    cfg = build_config(track_args(args, layout_path))  # --set and every other input checked before SUMMON runs
    with run_folder_lock(out, "--out"):  # one writer, taken before --force clears anything
        return _run_physics(args, out, cfg, layout_path)


def _run_physics(args, out: Path, cfg, layout_path: Path) -> int:
    from inferact.runs.atomic import atomic_write_json
    from inferact.runs.resume import FINISHED, RESUME, RUN_OUTPUTS, clear_run, finished_message
    from inferact.runs.run_kind import with_kind
    from inferact.track.train_command import finished, short_episode_warning, training_mode, training_segment
    from inferact.track.tracker import config_to_dict, load_motion_spec, setup, train_tracker
    from inferact.scene.catalogue import builtin_objects

    tracker_dir = out / "tracker"
    config_dict = config_to_dict(cfg)
    if args.force:
        clear_run(out, ("summary.json", "meta.json", "config.json") + (() if args.layout else ("summon",)))
    mode = training_mode(tracker_dir, config_dict, force=args.force, outputs=RUN_OUTPUTS)
    if mode == FINISHED and (out / "summary.json").is_file():
        print(finished_message(out))
        return 0
    objects = builtin_objects()  # the simulator's object slots know the built-in catalogue only
    motion = load_motion_spec(args.motion, 30.0, args.crop)
    # the run folder's own config.json: what this run is (the index reads tracker/config.json beside it)
    atomic_write_json(out / "config.json", {"kind": "summon_physics", "motion": args.motion, "seed": args.seed,
                                            "layout": str(layout_path), "category": args.category})
    with training_segment(out, cfg.env) as meta:
        if not args.layout:
            # classes per contact cluster from the motion (never the procedural ground truth's category)
            layout_path = run_summon_stage(motion, objects, args.category, out / "summon")
        st = setup(cfg)
        warn_if_cpu_stall_risk(st.config.ppo.num_envs, st.config.env.backend)
        short_episode_warning(st.config.env, st.motions)
        non_collision, slots = layout_non_collision(st.motions[0], layout_path, objects)
        print(f"{st.names[0]}: SUMMON layout {layout_path}: " + (", ".join(f"{s['object']} at ({s['x']:.2f}, {s['y']:.2f}, yaw {s['yaw']:.2f})" for s in slots) or "empty"))
        atomic_write_json(tracker_dir / "config.json", with_kind(config_dict, "track"))
        summary = train_tracker(st, tracker_dir, resume=mode == RESUME, progress=not args.quiet)
        record = physics_record(st.names[0], slots, non_collision, summary)
        record["seed"] = args.seed
        record["layout_file"] = str(layout_path)
        atomic_write_json(out / "summary.json", record)
        finished(meta, summary)  # False: the run is stopped (resumable), not finished
    nc = "n/a" if non_collision is None else f"{non_collision:.3f}"
    print(f"tracking score {record['tracking_score']:.3f}  success {record['success']:.2f}  non-collision {nc}")
    print(f"wrote {out / 'summary.json'}")
    return 0


def register(sub) -> None:
    from inferact.runs.cli_checks import add_force_option

    p = sub.add_parser("summon-physics", help="train the imitation controller with SUMMON's layout fixed; tracking score and success",
                       description="Run kinematic SUMMON on the motion (or take --layout), then train the imitation "
                                   "controller among SUMMON's objects and record tracking score, success and non-collision "
                                   "in OUT/summary.json. Rerunning the same command resumes an unfinished run.")
    p.add_argument("--motion", required=True, help="motion file (.npy / .npz) or proc:KIND:HEIGHT[:SEED]")
    p.add_argument("--layout", default=None, help="use this SUMMON run folder's layout.json (or a layout file) instead of running SUMMON")
    p.add_argument("--category", default=None, choices=CATEGORIES, help="object class for SUMMON (default: per contact cluster from the motion's poses)")
    p.add_argument("--crop", default="auto", choices=("auto", "none"), help="crop real clips to their interaction window")
    p.add_argument("--preset", default="smoke", choices=("smoke", "cpu", "paper"), help="PPO preset (smoke: CPU minutes; cpu: real learning on a few cores; paper: GPU)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--minutes", type=float, default=None,
                   help="training wall-time budget of this call (rerun to continue); the first compile comes on top")
    p.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="tracker config overrides, e.g. ppo.num_envs=4 eval.num_rollouts=2")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_force_option(p, "the run in --out: delete its outputs and start afresh", default="resume the same config, refuse another")
    p.set_defaults(func=run_physics_command)

