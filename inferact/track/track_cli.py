"""``inferact track train|eval``: the motion-imitation controller from the command line."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from inferact.runs.cli_checks import add_force_option, add_motion_option, check_int, check_output_folder
from inferact.track import train_command


def build_config(args) -> "TrackConfig":
    from inferact.runs.overrides import apply_overrides
    from inferact.track.tracker import TrackConfig, resolve_config

    cfg = TrackConfig(motions=tuple(args.motion), layout=args.layout, crop=args.crop, preset=args.preset, seed=args.seed)
    cfg = resolve_config(cfg)
    cfg = apply_overrides(cfg, args.set or [])
    cfg = dataclasses.replace(cfg, env=cfg.env.resolved())  # 'auto' made concrete: the run records what ran
    cfg = train_command.with_minutes(cfg, args.minutes)
    cfg.ppo.validate()
    cfg.warm_start.validate()
    return cfg


def cmd_train(args) -> int:
    from inferact.runs.run_dir import run_folder_lock, run_path

    cfg = build_config(args)
    from inferact.track.tracker import setup

    st = setup(cfg)  # loads and validates every input before anything compiles
    out = Path(args.out) if args.out else run_path("track", "tracker", "+".join(st.names), st.config.seed)
    if args.out:
        check_output_folder(out, "--out")
    with run_folder_lock(out, "--out"):  # one writer: a second training into this folder is refused here
        return _train(args, st, out)


def _train(args, st, out: Path) -> int:
    from inferact.track.tracker import config_to_dict, train_tracker

    cfg = st.config  # with the derived initial pose bias

    def announce(resume: bool) -> None:
        for name, layout in zip(st.names, st.layouts):
            slots = ", ".join(f"{s.object} at ({s.placement.x:.2f}, {s.placement.y:.2f}, yaw {s.placement.yaw:.2f})" for s in layout.slots) or "no object"
            print(f"{name}: {st.motions[st.names.index(name)].num_frames} frames; {slots}")
        train_command.short_episode_warning(cfg.env, st.motions)

    summary = train_command.run_training(args, out, "track", config_to_dict(cfg), cfg.env, cfg.ppo.num_envs,
                                         lambda resume: train_tracker(st, out, resume=resume, progress=not args.quiet),
                                         announce=announce)
    if summary is None:  # finished before
        return 0
    print(f"tracking score {summary['tracking_score']:.3f}  success {summary['success_rate']:.2f}  "
          f"({summary['env_steps'] / 1e6:.1f}M env steps, {summary['train_minutes']:.1f} min)")
    if not summary["finished"]:
        print(f"stopped at {summary['env_steps']} of {cfg.ppo.num_iterations * cfg.ppo.batch_size} env steps "
              "(--minutes); rerun the same command to continue")
    print(f"run folder: {out}")
    return 0


def cmd_eval(args) -> int:
    from inferact.eval.tracking import EvalConfig
    from inferact.track.tracker import evaluate_run

    check_int(args.rollouts, "--rollouts")
    result, report = evaluate_run(Path(args.run_dir), EvalConfig(num_rollouts=args.rollouts), backend=args.backend)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for c in report.clips:
            print(f"{c.motion:32s} tracking {c.tracking_score:.3f}  success {c.success_rate:.2f}  ({len(c.scores)} rollouts)")
        print(f"{'mean':32s} tracking {report.tracking_score:.3f}  success {report.success_rate:.2f}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("track", help="train / evaluate the motion-imitation controller",
                       description="The motion-imitation controller: PPO over the native MuJoCo or MJX tracking env (train, resumable), "
                                   "re-evaluation of a run's latest checkpoint on either backend (eval), results tables (publish).")
    s = p.add_subparsers(dest="track_command", metavar="SUBCOMMAND", required=True)
    t = s.add_parser("train", help="train the controller on clips (resumable)",
                     description="Train the PPO motion-imitation controller. Re-running the same command resumes an unfinished run.")
    add_motion_option(t)
    t.add_argument("--layout", default="auto", help="'auto' (the object each motion implies), 'none', or a layout JSON for every clip")
    t.add_argument("--crop", default="auto", choices=("auto", "none"), help="crop real clips to their interaction window")
    t.add_argument("--preset", default="smoke", choices=("smoke", "cpu", "paper"),
                   help="smoke: a 2-core CPU in minutes; cpu: real learning on a few cores (native backend); paper: GPU scale")
    t.add_argument("--seed", type=int, default=0, help="training seed (and the default run folder's s<seed>)")
    t.add_argument("--out", help="run folder (default runs/track/tracker/<motions>/s<seed>)")
    t.add_argument("--resume", action="store_true",
                   help="continue from the latest checkpoint in --out (an error when there is none; rerunning the same command resumes anyway)")
    add_force_option(t, "the run in --out: delete its outputs and start afresh", default="resume the same config, refuse another")
    t.add_argument("--minutes", type=float,
                   help="stop after this many minutes of training in this call (checkpoints; rerun to continue); "
                        "the first call's compile (about a minute on a CPU) comes on top")
    t.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="config overrides by dotted key, e.g. ppo.num_envs=4096 env.physics.iterations=2")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)
    e = s.add_parser("eval", help="evaluate a run's latest checkpoint (tracking score, success)",
                     description="Re-evaluate the latest checkpoint of a tracker run folder: tracking score and success "
                                 "rate per clip over perturbed rollouts. Writes nothing.")
    e.add_argument("run_dir", help="a tracker run folder (written by inferact track train)")
    e.add_argument("--rollouts", type=int, default=16, help="perturbed rollouts per clip (default 16)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    e.add_argument("--backend", choices=("auto", "native", "mjx"),
                   help="physics backend to evaluate on (default: the run's); a policy trained on one runs on the other")
    e.set_defaults(func=cmd_eval)
    from inferact.track.track_publish import register_publish

    register_publish(s)
