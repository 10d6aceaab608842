"""``inferact baseline summon-physics``: SUMMON's layout fixed, the imitation controller trained on it.

The run folder holds ``summon/`` (SUMMON's layout.json and summon.json, unless ``--layout``
names an existing one), ``tracker/`` (an ordinary tracker run: config, metrics, checkpoints,
its own summary) and ``summary.json``: the Table 1 record (method ``summon_physics``) with
the tracker's tracking score and success, evaluated as for INFERACT.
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
    """Non-collision score of ``motion`` against the layout file, and its slots as dicts."""
    from baselines.summon.body_geometry import motion_body_points
    from baselines.summon.noncollision import non_collision_score
    from inferact.scene.layout_io import load_layout

    layout = load_layout(layout_path, objects=objects)
    by_name = {o.name: o for o in objects}
    placed = [(by_name[s.object], s.placement) for s in layout.slots if s.object is not None]
    slots = [{"object": s.object, "x": s.placement.x, "y": s.placement.y, "yaw": s.placement.yaw} for s in layout.slots if s.object]
    if not placed:
        return None, slots
    body = motion_body_points(motion.qpos)
    return non_collision_score(body.points, body.on_surface, placed), slots


def run_summon_stage(motion, objects, category: str | None, out: Path) -> Path:
    """Run kinematic SUMMON on ``motion`` and write ``out/layout.json`` and ``out/summon.json``; returns the layout path."""
    from baselines.summon.run import STATUS_OK, run_summon

    result = run_summon(motion, list(objects), category=category)
    if result.status != STATUS_OK:
        raise InferactError(f"SUMMON placed nothing on {motion.name}: {result.message}; summon-physics needs a scene (pick a sit / lie clip)")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "layout.json"
    path.write_text(json.dumps(result.layout_json(), indent=2) + "\n")
    (out / "summon.json").write_text(json.dumps(result.to_json(), indent=2) + "\n")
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
    from inferact.rl.track_cli import build_config
    from inferact.rl.tracker import load_motion_spec, setup, train_tracker
    from inferact.scene.catalogue import builtin_objects

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InferactError(f"--out {out} is a file; pass a folder")
    if not args.motion.startswith("proc:") and not Path(args.motion).is_file():
        raise InferactError(f"motion file {args.motion} does not exist; pass a .npy / .npz clip or proc:KIND:HEIGHT[:SEED]")
    objects = builtin_objects()  # the simulator's object slots know the built-in catalogue only
    motion = load_motion_spec(args.motion, 30.0, args.crop)
    if args.layout:
        layout_path = resolve_layout_path(args.layout)
    else:
        category = args.category if args.category else (motion.layout[0].category if motion.layout else None)
        layout_path = run_summon_stage(motion, objects, category, out / "summon")
    cfg = build_config(track_args(args, layout_path))  # every input validated before anything compiles
    st = setup(cfg)
    warn_if_cpu_stall_risk(st.config.ppo.num_envs, st.config.env.backend)
    non_collision, slots = layout_non_collision(st.motions[0], layout_path, objects)
    print(f"{st.names[0]}: SUMMON layout {layout_path}: " + (", ".join(f"{s['object']} at ({s['x']:.2f}, {s['y']:.2f}, yaw {s['yaw']:.2f})" for s in slots) or "empty"))
    tracker_dir = out / "tracker"
    tracker_dir.mkdir(parents=True, exist_ok=True)
    from inferact.rl.tracker import config_to_dict

    (tracker_dir / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=2))
    summary = train_tracker(st, tracker_dir, resume=False, progress=not args.quiet)
    record = physics_record(st.names[0], slots, non_collision, summary)
    record["layout_file"] = str(layout_path)
    (out / "summary.json").write_text(json.dumps(record, indent=2) + "\n")
    nc = "n/a" if non_collision is None else f"{non_collision:.3f}"
    print(f"tracking score {record['tracking_score']:.3f}  success {record['success']:.2f}  non-collision {nc}")
    print(f"wrote {out / 'summary.json'}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("summon-physics", help="train the imitation controller with SUMMON's layout fixed; tracking score and success")
    p.add_argument("--motion", required=True, help="motion file (.npy / .npz) or proc:KIND:HEIGHT[:SEED]")
    p.add_argument("--layout", default=None, help="use this SUMMON run folder's layout.json (or a layout file) instead of running SUMMON")
    p.add_argument("--category", default=None, choices=CATEGORIES, help="object class for SUMMON (default: the procedural ground truth's, else every object)")
    p.add_argument("--crop", default="auto", choices=("auto", "none"), help="crop real clips to their interaction window")
    p.add_argument("--preset", default="smoke", choices=("smoke", "paper"), help="PPO preset (smoke: CPU minutes; paper: GPU)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--minutes", type=float, default=None, help="training wall-time budget")
    p.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="tracker config overrides, e.g. ppo.num_envs=4 eval.num_rollouts=2")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_physics_command)

