"""`inferact export`: BVH round trip, GLB placements, and the command on constructed run folders (no compile)."""

import json
import math

import numpy as np
import pytest
import trimesh

from inferact.character import skeleton as sk
from inferact.character.kinematics import forward_kinematics
from inferact.cli import main
from inferact.viz.trajectory import Trajectory
from inferact.export.axes import ZUP_TO_YUP, homogeneous
from inferact.export.bvh import write_bvh
from inferact.export.scene_glb import write_glb
from inferact.motion.motion import Motion
from inferact.motion.procedural import synthesize
from inferact.scene.catalogue import builtin_objects
from inferact.scene.layout_io import layout_to_dict
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot
from readers import read_bvh

OBJECTS = {o.name: o for o in builtin_objects()}


def placement_from_matrix(m: np.ndarray) -> Placement:
    """Inverse of ``ZUP_TO_YUP @ scene_glb.placement_matrix`` for a node transform read back from a GLB."""
    z = homogeneous(ZUP_TO_YUP).T @ np.asarray(m, float)
    return Placement(float(z[0, 3]), float(z[1, 3]), math.atan2(z[1, 0], z[0, 0]))


def _bvh_body_positions(path):
    bvh = read_bvh(path)
    idx = [bvh.names.index(n) for n in sk.BODY_NAMES]
    return bvh, bvh.positions[:, idx] @ ZUP_TO_YUP  # back to inferact's z-up world


def test_bvh_round_trip_matches_body_positions_below_a_millimetre(tmp_path):
    motion = synthesize("sit", 0.45)
    qpos = motion.qpos.copy()
    # every hinge far from the reference pose (all three axes of every ball joint used) and a turning root
    qpos[:, 7:] += np.random.default_rng(0).uniform(-0.6, 0.6, size=qpos[:, 7:].shape)
    yaw = np.linspace(0, 2.5, len(qpos))
    qpos[:, 3:7] = np.stack([np.cos(yaw / 2), 0.1 * np.ones_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)], 1)
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    path = write_bvh(tmp_path / "m.bvh", qpos, motion.fps)
    bvh, back = _bvh_body_positions(path)
    want, _ = forward_kinematics(qpos)
    assert bvh.names[0] == "pelvis" and len(bvh.names) == sk.NUM_BODIES
    assert bvh.frame_time == pytest.approx(1.0 / motion.fps, rel=1e-6) and back.shape == want.shape
    assert np.max(np.abs(back - want)) < 1e-3
    assert not list(tmp_path.glob(".*.tmp"))


def test_glb_loads_back_with_every_object_at_its_placement(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    sphere.apply_translation((0, 0, 0.3))
    imported = ObjectSpec("imported_ball", "other", (Box((0, 0, 0.3), (0.3, 0.3, 0.3)),), 0.6,
                          mesh_factory=lambda: sphere.copy(), source="ball.obj")
    no_mesh = ObjectSpec("bare_crate", "other", (Box((0, 0, 0.2), (0.25, 0.25, 0.2)), Box((0, 0.3, 0.5), (0.25, 0.05, 0.1))), 0.4)
    table = {**OBJECTS, imported.name: imported, no_mesh.name: no_mesh}
    layout = Layout((Slot("armchair", Placement(0.31, 1.17, 0.7)), Slot(None), Slot("imported_ball", Placement(-1.25, 0.5, -2.6)),
                     Slot("bare_crate", Placement(2.0, -0.4, 3.1))))
    path = write_glb(tmp_path / "scene.glb", layout, table)
    scene = trimesh.load(path, force="scene")
    nodes = scene.graph.nodes_geometry
    assert sorted(nodes) == ["slot0_armchair", "slot2_imported_ball", "slot3_bare_crate"]
    for i, slot in enumerate(layout.slots):
        if slot.object is None:
            continue
        transform, geom = scene.graph.get(f"slot{i}_{slot.object}")
        got = placement_from_matrix(transform)
        assert abs(got.x - slot.placement.x) < 1e-3 and abs(got.y - slot.placement.y) < 1e-3
        assert abs(math.remainder(got.yaw - slot.placement.yaw, 2 * math.pi)) < 1e-3
    assert len(scene.geometry["slot2_imported_ball"].vertices) == len(sphere.vertices)  # the mesh, not the box proxy
    assert len(scene.geometry["slot3_bare_crate"].faces) == 24  # two boxes
    # glTF is y-up: the armchair stands on y = 0 and rises along +y
    placed = scene.geometry["slot0_armchair"].copy().apply_transform(scene.graph.get("slot0_armchair")[0])
    lo, hi = placed.bounds
    assert lo[1] == pytest.approx(0.0, abs=1e-6) and hi[1] > 0.5


def _summon_run(tmp_path):
    run = tmp_path / "summon_run"
    run.mkdir()
    layout = Layout((Slot("chair_dining", Placement(0.1, 0.9, 3.0)),))
    (run / "layout.json").write_text(json.dumps(layout_to_dict(layout)))
    (run / "summon.json").write_text(json.dumps({"motion": "sit_h0.45_s0", "method": "summon", "objects": "builtin"}))
    return run, layout


def test_export_of_a_summon_run_writes_its_scene_and_refuses_to_overwrite(tmp_path, capsys):
    run, layout = _summon_run(tmp_path)
    assert main(["export", str(run)]) == 0
    assert "scene only" in capsys.readouterr().out
    scene = trimesh.load(run / "export" / "sit_h0.45_s0.glb", force="scene")
    (node,) = scene.graph.nodes_geometry
    got = placement_from_matrix(scene.graph.get(node)[0])
    assert (got.x, got.y) == pytest.approx((0.1, 0.9), abs=1e-3)
    assert main(["export", str(run), "--format", "glb"]) == 2
    err = capsys.readouterr().err
    assert "exists; pass --force" in err and err.count("\n") == 1
    assert main(["export", str(run), "--format", "glb", "--force"]) == 0
    assert main(["export", str(run), "--format", "bvh"]) == 2
    assert "no trained controller" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing")]) == 2


def test_export_of_a_trained_run_uses_its_saved_rollout(tmp_path):
    """A run whose `suite media` trajectory is current: BVH and .npz of the simulated motion, no rollout compiled."""
    run = tmp_path / "track_run"
    (run / "checkpoints").mkdir(parents=True)
    ref = synthesize("sit", 0.45)
    sim = ref.qpos + np.concatenate([np.zeros((len(ref.qpos), 7)), 0.05 * np.ones((len(ref.qpos), 28))], 1)
    layout = Layout((Slot("chair_dining", Placement(0.0, 0.6, math.pi)),))
    contact = (np.arange(len(sim) - 1) > 100).astype(np.float32)
    Trajectory(ref.name, ref.fps, sim, ref.qpos, {"contact": contact}, layout).save(run / "trajectory.npz")
    summary = {"clips": [{"motion": ref.name, "layout": layout_to_dict(layout)}], "finished": True}
    (run / "summary.json").write_text(json.dumps(summary))
    (run / "media.json").write_text(json.dumps({"summary_mtime": (run / "summary.json").stat().st_mtime}))
    out = tmp_path / "out"
    assert main(["export", str(run), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [f"{ref.name}.{ext}" for ext in ("bvh", "glb", "npz")]
    _, back = _bvh_body_positions(out / f"{ref.name}.bvh")
    want, _ = forward_kinematics(sim)
    assert np.max(np.abs(back - want)) < 1e-3  # the simulated motion, not the reference
    with np.load(out / f"{ref.name}.npz") as d:
        np.testing.assert_allclose(d["qpos"], sim, atol=1e-9)
        assert float(d["fps"]) == ref.fps and d["contact"].sum() == contact.sum()
        Motion(str(d["name"]), float(d["fps"]), d["qpos"], d["qvel"], d["body_pos"], d["contact"])
