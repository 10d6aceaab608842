"""``inferact layout train|eval``: scene layout generation by dual optimisation, from the command line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from inferact.errors import InferactError
from inferact.runs.cli_checks import add_force_option, add_motion_option, check_int, check_output_folder
from inferact.runs.resume import RUN_OUTPUTS
from inferact.track import train_command

from ablations.variants import VARIANTS

VARIANT_NAMES = tuple(VARIANTS)


def build_config(args):
    from inferact.runs.overrides import apply_overrides
    from inferact.layout.config import LayoutConfig, resolve_config, sync_network
    from inferact.scene.catalogue import load_objects

    cfg = LayoutConfig(motions=tuple(args.motion), objects=args.objects, variant=args.variant, crop=args.crop,
                       preset=args.preset, seed=args.seed)
    num_objects = len(load_objects(args.objects))
    cfg = sync_network(apply_overrides(resolve_config(cfg, num_objects), args.set or []), num_objects)
    cfg = dataclasses.replace(cfg, env=cfg.env.resolved())  # 'auto' made concrete: the run records what ran
    cfg = train_command.with_minutes(cfg, args.minutes)
    cfg.validate()
    return cfg


def cmd_train(args) -> int:
    from inferact.runs.run_dir import run_folder_lock, run_path
    from inferact.layout.dual import config_to_dict, setup

    cfg = build_config(args)
    st = setup(cfg)  # loads and validates every input before anything compiles
    cfg = st.config  # with the controller's initial pose bias derived from the clips
    out = Path(args.out) if args.out else run_path("layout", cfg.variant, "+".join(st.names), cfg.seed)
    config_dict = config_to_dict(cfg)
    if args.out:
        check_output_folder(out, "--out")
    with run_folder_lock(out, "--out"):  # one writer: a second training into this folder is refused here
        return _train(args, st, out, config_dict)


def _train(args, st, out: Path, config_dict: dict) -> int:
    from inferact.layout.dual import check_resumable, train_layout

    cfg = st.config
    outputs = RUN_OUTPUTS + ("generator.json", "layout.json", "pseudo_labels.csv", "layout_checkpoints")

    def announce(resume: bool) -> None:
        print(f"{cfg.variant}: {', '.join(f'{m.name} ({m.num_frames} frames)' for m in st.motions)}; {len(st.objects)} objects; "
              f"{cfg.ppo.num_iterations} iterations of {cfg.ppo.batch_size} steps" + (" (resuming)" if resume else ""))
        train_command.short_episode_warning(cfg.env, st.motions)
        from inferact.layout.outputs import initial_placement

        for rec in initial_placement(st):
            gt = f"; {', '.join(f'{d:.2f}' for d in rec['mean_to_gt_m'])} m from the ground truth" if "mean_to_gt_m" in rec else ""
            print(f"{rec['motion']}: initial placement mean ({rec['mean_xy'][0]:.2f}, {rec['mean_xy'][1]:.2f}), "
                  f"std ({rec['std_xy'][0]:.2f}, {rec['std_xy'][1]:.2f}) m{gt}")

    # check_resumable: a checkpoint without the generator's state is refused before anything is written
    summary = train_command.run_training(args, out, "layout", config_dict, cfg.env, cfg.ppo.num_envs,
                                         lambda resume: train_layout(st, out, resume=resume, progress=not args.quiet),
                                         outputs=outputs, check_resume=check_resumable, announce=announce)
    if summary is None:  # finished before
        return 0
    _print_records(summary["records"])
    print(f"run folder: {out}")
    return 0


def _print_records(records: list[dict]) -> None:
    for r in records:
        gt = ""
        if "gt_placement" in r:
            gt = f"  (gt {r['gt_category']} h={r['gt_support_height']:.2f}; err {r.get('placement_error_m', float('nan')):.2f} m, {r.get('yaw_error_deg', float('nan')):.0f} deg)"
        p = r["placement"] or [float("nan")] * 3
        print(f"{r['motion']}: {r['top_object']} p={r['top_object_prob']:.2f} h={r['support_height']:.2f} at "
              f"({p[0]:.2f}, {p[1]:.2f}, yaw {p[2]:.2f}){gt}  tracking {r['tracking_score']:.3f} success {r['success']:.2f}")
        if len(r.get("layout", [])) > 1:  # several objects (L from the pose clusters): every slot and its error
            for j, slot in enumerate(r["layout"]):
                print(f"  slot {j}: {slot['object']} at ({slot['x']:.2f}, {slot['y']:.2f}, yaw {slot['yaw']:.2f})")
            for g, err in zip(r.get("gt_layout", []), r.get("placement_errors_m", [])):
                print(f"  ground-truth {g['category']}: nearest slot {err:.2f} m away")


def evaluate_run(run_dir: Path, num_rollouts: int | None = None) -> dict:
    """Re-evaluate a layout run: its most probable layouts with the controller of its latest checkpoint."""
    from inferact.eval.tracking import EvalConfig
    from inferact.layout.dual import config_from_dict, setup
    from inferact.layout.outputs import evaluate_layouts, most_probable_layouts, summary_records
    from inferact.rl import checkpoint as ckpt
    from inferact.rl.networks import make_ppo_networks
    from inferact.rl.ppo import init_train_state

    config_path, dist_path = run_dir / "config.json", run_dir / "generator.json"
    if not config_path.exists():
        raise InferactError(f"{run_dir} is not a layout run folder (no config.json); train one with inferact layout train")
    if not dist_path.exists():
        raise InferactError(f"{run_dir} has no generator.json yet; finish (or rerun) inferact layout train ... --out {run_dir}")
    cfg = config_from_dict(json.loads(config_path.read_text()))
    if num_rollouts is not None:
        cfg = dataclasses.replace(cfg, eval=EvalConfig(num_rollouts=num_rollouts))
    latest = ckpt.latest_checkpoint(run_dir / "checkpoints")
    if latest is None:
        raise InferactError(f"{run_dir} has no controller checkpoint; train first (inferact layout train ... --out {run_dir})")
    ckpt.verify_checkpoint(latest)  # a damaged checkpoint is refused before the env compiles
    st = setup(cfg)
    distribution = json.loads(dist_path.read_text())
    layouts = most_probable_layouts(distribution)
    env = st.env()
    networks = make_ppo_networks(cfg.ppo.network, env.observation_size, env.action_size, cfg.ppo.obs_clip)
    ts = ckpt.load_checkpoint(latest, init_train_state(env, networks, cfg.ppo))
    report = evaluate_layouts(st, layouts, networks, ts.model_params)
    train_seconds = json.loads((run_dir / "train_state.json").read_text())["train_seconds"] if (run_dir / "train_state.json").exists() else 0.0
    return {"checkpoint": str(latest), "records": summary_records(st, distribution, layouts, report, train_seconds)}


def cmd_eval(args) -> int:
    if args.rollouts is not None:
        check_int(args.rollouts, "--rollouts")
    result = evaluate_run(Path(args.run_dir), args.rollouts)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        _print_records(result["records"])
    return 0


def register(sub) -> None:
    p = sub.add_parser("layout", help="generate scene layouts from motion by dual optimisation (INFERACT)",
                       description="INFERACT: the controller and the scene layout generator trained together (train, "
                                   "resumable), and re-evaluation of a run's most probable layouts (eval).")
    s = p.add_subparsers(dest="layout_command", metavar="SUBCOMMAND", required=True)
    t = s.add_parser("train", help="train the controller and the layout generator together (resumable)",
                     description="Dual optimisation of the imitation controller and the scene layout generator. "
                                 "Re-running the same command continues an unfinished run.")
    add_motion_option(t)
    t.add_argument("--objects", default="builtin", help="'builtin' (32 objects) or a folder of object JSONs / meshes")
    t.add_argument("--variant", default="full", choices=VARIANT_NAMES, help="ablation variant (ablations/variants.py)")
    t.add_argument("--crop", default="auto", choices=("auto", "none"), help="crop real clips to their interaction window")
    t.add_argument("--preset", default="smoke", choices=("smoke", "cpu", "paper"), help="smoke: 2-core CPU in minutes; cpu: real learning on a few cores (native backend); paper: GPU scale")
    t.add_argument("--seed", type=int, default=0, help="training seed (and the default run folder's s<seed>)")
    t.add_argument("--out", help="run folder (default runs/layout/<variant>/<motions>/s<seed>)")
    t.add_argument("--minutes", type=float,
                   help="stop after this many minutes of training in this call (checkpoints; rerun to continue); "
                        "the first call's compile (minutes on a CPU) comes on top")
    t.add_argument("--resume", action="store_true",
                   help="continue from the latest checkpoint in --out (an error when there is none; rerunning the same command resumes anyway)")
    add_force_option(t, "the run in --out: delete its outputs and start afresh", default="resume the same config, refuse another")
    t.add_argument("--set", nargs="*", metavar="KEY=VALUE",
                   help="config overrides by dotted key, e.g. hold_steps=256 prior.alpha=1 ppo.num_envs=4096")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)
    e = s.add_parser("eval", help="evaluate a run's most probable layouts with its latest controller",
                     description="Re-evaluate a layout run folder: its generator's most probable layout per clip, tracked "
                                 "by the controller of its latest checkpoint. Writes nothing.")
    e.add_argument("run_dir", help="a layout run folder (written by inferact layout train)")
    e.add_argument("--rollouts", type=int, help="perturbed rollouts per clip (default: the run's eval setting)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    e.set_defaults(func=cmd_eval)
