"""What a layout run leaves in its folder, and how it is read back.

``generator.json``  per motion and slot: every object's probability and its placement mean and std
                    (metres / radians), plus the pose priors in use;
``layout.json``     the most probable layout of the first motion (``layouts/<motion>.json`` for every
                    motion), in the :mod:`inferact.scene.layout_io` format: per active slot the most
                    probable object at its placement mean;
``pseudo_labels.csv`` per reference frame: V(p,1), V(p,0), the Eq. (4) label and the kinematic label;
``metrics.jsonl`` / ``learning_curve.csv`` per window: tracking score (mean per-step tracking reward of
                    the window's exploring rollouts on the clip), generator return, top object and its probability;
                    per curve point (``kind: eval``, every ``num_iterations // curve_points`` iterations): the
                    deterministic evaluation of the current most probable layout, as in the summary (the
                    ablation curves read these);
``summary.json``    the most probable layout evaluated with the final controller (fresh deterministic
                    rollouts, :func:`inferact.eval.tracking.evaluate`), one record per motion.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from inferact.eval.placement import DEFINITION as PLACEMENT_ERROR_DEFINITION
from inferact.eval.placement import placement_errors
from inferact.runs.atomic import atomic_savefig, atomic_write_json, atomic_write_text
from inferact.runs.tensorboard_log import write_events
from inferact.layout import frame_value as fv
from inferact.layout import generator as gen
from inferact.scene.types import Layout, Placement, Slot


def _probs(S, st) -> np.ndarray:
    """(M, L, N) object probabilities."""
    motions = jnp.arange(len(st.motions), dtype=jnp.int32)
    return np.asarray(jax.nn.softmax(gen.object_logits(S.gen_params, motions, st.shape), axis=-1))


def placement_std_units(half_extent, std_u) -> list[float]:
    """A normalised placement std (x, y, yaw in [-1, 1] units) in metres, metres, radians: the generator
    realises x and y over the placement region's half extent and yaw over pi."""
    return [float(half_extent[0] * std_u[0]), float(half_extent[1] * std_u[1]), float(math.pi * std_u[2])]


def top_objects(S, st) -> dict:
    """Slot 0's most probable object, its probability and placement mean (x, y, yaw) per motion (for the learning curve)."""
    p = _probs(S, st)[:, 0]
    best = np.argmax(p, axis=-1).astype(np.int32)
    motions = jnp.arange(len(st.motions), dtype=jnp.int32)
    slot_ids = jnp.broadcast_to(jnp.asarray(best)[:, None], (len(st.motions), st.config.env.num_slots))
    u = gen.placement_mean(S.gen_params, motions, slot_ids, st.shape)[:, :1]
    q = np.asarray(gen.realise(u, motions, st.frame.centre, st.frame.half_extent))[:, 0]
    std_u = np.exp(gen.object_log_std(S.gen_params, st.config.generator, len(st.objects)))[best]
    half = np.asarray(st.frame.half_extent)
    return {"top_object": {n: st.objects[int(best[m])].name for m, n in enumerate(st.names)},
            "top_object_prob": {n: float(np.max(p[m])) for m, n in enumerate(st.names)},
            "top_placement": {n: [float(v) for v in q[m]] for m, n in enumerate(st.names)},
            # its placement std in metres, metres, radians
            "top_placement_std": {n: placement_std_units(half[m], std_u[m]) for m, n in enumerate(st.names)}}


def generator_distribution(S, st) -> dict:
    """The generator's distribution per motion and slot (see the module docstring)."""
    M, L, N = len(st.motions), st.config.env.num_slots, len(st.objects)
    probs = _probs(S, st)
    std_u = np.exp(gen.object_log_std(S.gen_params, st.config.generator, N))
    active = np.asarray(S.active_slots)
    out = {"motions": []}
    for m, name in enumerate(st.names):
        half = st.frame.half_extent[m]
        std = [placement_std_units(half, s) for s in std_u]
        slots = []
        for j in range(L):
            ids = jnp.arange(N, dtype=jnp.int32)
            motion = jnp.full((N,), m, jnp.int32)
            slot_ids = jnp.broadcast_to(ids[:, None], (N, L))
            u = np.asarray(gen.placement_mean(S.gen_params, motion, slot_ids, st.shape))[:, j]
            q = np.asarray(gen.realise(jnp.asarray(u)[:, None, :], motion, st.frame.centre, st.frame.half_extent))[:, 0]
            objects = [{"object": o.name, "category": o.category, "support_height": o.support_height,
                        "probability": float(probs[m, j, i]), "placement_mean": [float(v) for v in q[i]],
                        "placement_std": std[i]}
                       for i, o in enumerate(st.objects)]
            # the slot's placement_std: its most probable object's (every object's when the std is shared)
            slots.append({"slot": j, "active": bool(j < active[m]), "placement_std": std[int(np.argmax(probs[m, j]))],
                          "objects": sorted(objects, key=lambda r: -r["probability"])})
        prior = {"centres": np.asarray(S.prior_centres[m, : int(S.prior_count[m])]).tolist(),
                 "yaw_weight": np.asarray(S.prior_yaw_weight[m, : int(S.prior_count[m])]).tolist()}
        out["motions"].append({"motion": name, "active_slots": int(active[m]), "pose_priors": prior, "slots": slots,
                               "placement_frame": {"centre": st.frame.centre[m].tolist(), "half_extent": st.frame.half_extent[m].tolist()}})
    return out


def most_probable_layouts(distribution: dict) -> list[Layout]:
    """Per motion: each active slot's most probable object at its placement mean."""
    layouts = []
    for rec in distribution["motions"]:
        slots = []
        for s in rec["slots"]:
            if s["active"]:
                best = s["objects"][0]
                slots.append(Slot(best["object"], Placement(*best["placement_mean"])))
        layouts.append(Layout(tuple(slots)))
    return layouts


def write_pseudo_labels(S, st, path: Path) -> Path:
    v1, v0 = (np.asarray(v) for v in (fv.frame_value(S.fv_params, jnp.asarray(st.features), 1.0),
                                      fv.frame_value(S.fv_params, jnp.asarray(st.features), 0.0)))
    labels = fv.pseudo_labels(v1, v0)
    kin = np.concatenate(st.kinematic_labels)
    rows = ["motion,frame,v_contact,v_free,label,kinematic_label"]
    for m, (name, start) in enumerate(zip(st.names, st.row_starts)):
        for f in range(st.motions[m].num_frames):
            r = start + f
            rows.append(f"{name},{f},{v1[r]:.5f},{v0[r]:.5f},{int(labels[r])},{int(kin[r])}")
    atomic_write_text(path, "\n".join(rows) + "\n")
    return path


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def write_learning_curve(run_dir: Path, steps_per_iteration: int | None = None) -> Path:
    """``learning_curve.csv`` (+ ``.png``, + the TensorBoard events) from the records of ``metrics.jsonl``."""
    records = read_jsonl(run_dir / "metrics.jsonl")
    write_events(run_dir, records, steps_per_iteration)
    windows = [r for r in records if r.get("kind") == "window"]
    rows = ["iteration,env_steps,train_minutes,motion,window_tracking_score,generator_return,track_return,prior_penalty,contact_rate,top_object,top_object_prob"]
    for r in windows:
        for name in r["generator_return"]:
            rows.append(f"{r['iteration']},{r['env_steps']},{r['train_seconds'] / 60:.3f},{name},{r['window_tracking_score'][name]:.5f},"
                        f"{r['generator_return'][name]:.5f},{r['track_return'][name]:.5f},{r['prior_penalty'][name]:.5f},"
                        f"{r['contact_rate'][name]:.4f},{r['top_object'][name]},{r['top_object_prob'][name]:.4f}")
    path = run_dir / "learning_curve.csv"
    atomic_write_text(path, "\n".join(rows) + "\n")
    if windows:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
        for name in windows[0]["generator_return"]:
            x = [r["iteration"] for r in windows]
            for a, key in zip(ax, ("window_tracking_score", "generator_return", "top_object_prob")):
                a.plot(x, [r[key][name] for r in windows], label=name)
        for a, t in zip(ax, ("tracking score", "generator return", "top object prob")):
            a.set_xlabel("controller update"), a.set_ylabel(t), a.grid(alpha=0.3)
        ax[0].legend(fontsize=7)
        fig.tight_layout()
        atomic_savefig(fig, run_dir / "learning_curve.png", dpi=110)
        plt.close(fig)
    return path


def layout_evaluator(st, networks):
    """The deterministic evaluation (Table 1's protocol) with the layout as an argument, compiled once per run."""
    from inferact.eval.tracking import LayoutEvaluator, eval_env_config

    return LayoutEvaluator(st.env(eval_env_config(st.config.env, st.config.eval)), networks, st.names, st.config.eval)


def layout_arrays_of(evaluator, layouts: list[Layout]) -> tuple[np.ndarray, np.ndarray]:
    """(M, L) object ids and (M, L, 3) placements of per-motion layouts, in the evaluator env's slot format."""
    from inferact.sim.slots import layout_arrays

    env = evaluator.env
    pairs = [layout_arrays(layout, env.objects, env.config.num_slots) for layout in layouts]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def evaluate_layouts(st, layouts: list[Layout], networks, params, evaluator=None):
    """Tracking score and success of the controller on each motion with its layout fixed."""
    evaluator = evaluator or layout_evaluator(st, networks)
    return evaluator(params, *layout_arrays_of(evaluator, layouts))


def curve_point(S, st, evaluator, params, iteration: int) -> dict:
    """One ablation-curve point: the current generator's most probable layouts, evaluated deterministically."""
    layouts = most_probable_layouts(generator_distribution(S, st))
    report = evaluator(params, *layout_arrays_of(evaluator, layouts))
    return {"kind": "eval", "iteration": iteration,
            "tracking_score": {c.motion: c.tracking_score for c in report.clips},
            "success": {c.motion: c.success_rate for c in report.clips},
            "layout": {n: [[s.object, s.placement.x, s.placement.y, s.placement.yaw] for s in lay.slots]
                       for n, lay in zip(st.names, layouts)}}


def initial_placement(st) -> list[dict]:
    """Per motion: the initial placement distribution (slot 0's mixture mean over objects, std) and, where
    the motion has ground truth, the distance from that mean to each ground-truth object (metres)."""
    params, shape = gen.initial_generator(st), st.shape
    N = len(st.objects)
    std_u = np.exp(gen.object_log_std(params, st.config.generator, N))[0]  # the same for every object at the start
    out = []
    for m, motion in enumerate(st.motions):
        ids = jnp.arange(N, dtype=jnp.int32)
        mids = jnp.full((N,), m, jnp.int32)
        u = gen.placement_mean(params, mids, jnp.broadcast_to(ids[:, None], (N, shape.num_slots)), shape)[:, :1]
        q = np.asarray(gen.realise(u, mids, st.frame.centre, st.frame.half_extent))[:, 0]
        p = np.asarray(jax.nn.softmax(gen.object_logits(params, mids[:1], shape), -1))[0, 0]
        mean_xy = (p[:, None] * q[:, :2]).sum(0)
        half = st.frame.half_extent[m]
        std = placement_std_units(half, std_u)
        rec = {"motion": motion.name, "mean_xy": [float(v) for v in mean_xy], "std_xy": std[:2], "std_yaw": std[2],
               "region_centre": st.frame.centre[m].tolist(), "region_half_extent": half.tolist()}
        if motion.layout:
            rec["mean_to_gt_m"] = [float(math.hypot(mean_xy[0] - g.x, mean_xy[1] - g.y)) for g in motion.layout]
        labels = st.kinematic_labels[m]
        if labels.any():  # for clips without ground truth: how far the start is from where the body is supported
            pelvis = motion.qpos[labels, :2].mean(0)
            rec["mean_to_contact_pelvis_m"] = float(math.hypot(*(mean_xy - pelvis)))
        out.append(rec)
    return out


def summary_records(st, distribution: dict, layouts: list[Layout], report, train_seconds: float) -> list[dict]:
    from inferact.runs.run_dir import device_string, git_state

    commit, device = git_state().get("commit"), device_string()
    initial = initial_placement(st)
    by_name = {o.name: o for o in st.objects}
    records = []
    for m, (motion, layout, clip) in enumerate(zip(st.motions, layouts, report.clips)):
        top = distribution["motions"][m]["slots"][0]["objects"][0]
        slot = layout.slots[0] if layout.slots else None
        rec = {
            "motion": motion.name, "variant": st.config.variant, "seed": st.config.seed,
            "top_object": top["object"], "top_object_category": top["category"], "top_object_prob": top["probability"],
            "support_height": by_name[top["object"]].support_height,
            "placement": [slot.placement.x, slot.placement.y, slot.placement.yaw] if slot else None,
            "layout": [{"object": s.object, "x": s.placement.x, "y": s.placement.y, "yaw": s.placement.yaw} for s in layout.slots],
            "success": clip.success_rate, "tracking_score": clip.tracking_score, "contact_rate": clip.contact_rate,
            "train_minutes": train_seconds / 60.0, "device": device, "commit": commit,
            "num_objects": len(layout.slots), "initial_placement": initial[m],
        }
        if motion.layout:
            rec["gt_layout"] = [{"category": g.category, "support_height": g.support_height, "x": g.x, "y": g.y, "yaw": g.yaw}
                                for g in motion.layout]
            # one definition for every method (inferact.eval.placement): per ground-truth object, the support-centre
            # distance to the placed object nearest to it, and that object's yaw error modulo both shapes' symmetry
            errors = placement_errors([(by_name[s.object], s.placement) for s in layout.slots if s.object is not None],
                                      motion.layout)
            rec["placement_errors_m"] = [e["position_error"] for e in errors]
            rec["placement_error_compares"] = PLACEMENT_ERROR_DEFINITION
            gt = motion.layout[0]
            rec.update(gt_placement=[gt.x, gt.y, gt.yaw], gt_support_height=gt.support_height, gt_category=gt.category)
            if slot:
                rec["placement_error_m"] = errors[0]["position_error"]
                rec["yaw_error_deg"] = errors[0]["yaw_error_deg"]
                rec["support_height_error_m"] = abs(rec["support_height"] - gt.support_height)
        records.append(rec)
    return records


def write_outputs(st, run_dir: Path, S, networks, params, iteration: int, train_seconds: float, finished: bool,
                  evaluator=None) -> dict:
    """Write every output file of a run (see the module docstring) and return the summary."""
    from inferact.scene.layout_io import save_layout

    distribution = generator_distribution(S, st)
    distribution["iteration"] = iteration
    distribution["initial_placement"] = initial_placement(st)
    atomic_write_json(run_dir / "generator.json", distribution)
    layouts = most_probable_layouts(distribution)
    (run_dir / "layouts").mkdir(exist_ok=True)
    for name, layout in zip(st.names, layouts):
        save_layout(layout, run_dir / "layouts" / f"{name}.json")
    save_layout(layouts[0], run_dir / "layout.json")
    write_pseudo_labels(S, st, run_dir / "pseudo_labels.csv")
    write_learning_curve(run_dir, st.config.ppo.batch_size)
    report = evaluate_layouts(st, layouts, networks, params, evaluator)
    records = summary_records(st, distribution, layouts, report, train_seconds)
    summary = {**records[0], "records": records, "iteration": iteration, "env_steps": iteration * st.config.ppo.batch_size,
               "finished": bool(finished)}
    atomic_write_json(run_dir / "summary.json", summary)  # last: its "finished" marks the run as done
    return summary
