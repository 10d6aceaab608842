"""Rerun recordings: capsule convention, entities and row counts, and `rerun rrd verify`."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from inferact.character import skeleton as sk
from inferact.character.kinematics import forward_kinematics, geom_poses
from inferact.errors import InferactError
from inferact.motion.derive import motion_from_qpos
from inferact.scene.types import Box, Layout, ObjectSpec, Placement, Slot
from inferact.viz.recording import capsule_to_rerun, write_preview_recording

RERUN = Path(sys.executable).with_name("rerun")
if not RERUN.exists():  # an interpreter outside the venv: use the rerun on PATH
    RERUN = Path(shutil.which("rerun") or "rerun")


def rrd_verify(path):
    return subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)


def rrd_rows(path) -> dict[str, int]:
    """Entity path -> largest chunk row count, from `rerun rrd print`."""
    out = subprocess.run([str(RERUN), "rrd", "print", str(path)], capture_output=True, text=True, timeout=60).stdout
    rows = {}
    for line in out.splitlines():
        if line.startswith("Chunk(") and " rows " in line:
            n = int(line.split(" with ")[1].split(" rows")[0])
            entity = line.split(" - ")[1].strip()
            rows[entity] = max(rows.get(entity, 0), n)
    return rows


def test_capsule_endpoints_match_mujoco_fromto_constructed():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 3))
    axis = (b - a) / np.linalg.norm(b - a)
    # a MuJoCo fromto capsule: frame at the midpoint, local z along from -> to, any roll about z
    rot = Rotation.align_vectors([axis], [[0, 0, 1]])[0] * Rotation.from_rotvec([0, 0, 0.7])
    R = rot.as_matrix()
    assert np.allclose(R[:, 2], axis)
    trans, quat = capsule_to_rerun((a + b) / 2, R, np.linalg.norm(b - a))
    rr_rot = Rotation.from_quat(quat[0]).as_matrix()  # xyzw
    assert np.allclose(rr_rot, R)
    start, end = trans[0], trans[0] + np.linalg.norm(b - a) * rr_rot[:, 2]  # Rerun spans 0..length along +z
    assert np.allclose(start, a) and np.allclose(end, b)


def test_capsule_endpoints_match_the_humanoid_geoms():
    rng = np.random.default_rng(1)
    q = np.zeros((3, sk.QPOS_DIM))
    q[:, :3] = (0.3, -0.2, 0.9)
    q[:, 3:7] = Rotation.from_rotvec(rng.normal(size=(3, 3)) * 0.5).as_quat(scalar_first=True)
    q[:, 7:] = rng.uniform(sk.DOF_LOW, sk.DOF_HIGH, size=(3, sk.NUM_DOF)) * 0.6
    pos, mat = geom_poses(q)
    body_pos, body_quat = forward_kinematics(q)
    g = 0
    for bi, body in enumerate(sk.BODIES):
        for spec in body.geoms:
            if spec.kind == "capsule":
                a, b = np.array(spec.fromto[:3]), np.array(spec.fromto[3:])
                L = np.linalg.norm(b - a)
                trans, quat = capsule_to_rerun(pos[:, g], mat[:, g], np.full(3, L))
                Rb = Rotation.from_quat(body_quat[:, bi], scalar_first=True).as_matrix()
                want_a = body_pos[:, bi] + np.einsum("tij,j->ti", Rb, a)
                want_b = body_pos[:, bi] + np.einsum("tij,j->ti", Rb, b)
                got_end = trans + L * Rotation.from_quat(quat).as_matrix()[:, :, 2]
                # MuJoCo may orient a fromto capsule's z either way (it does flip the clavicles); the segment must match
                same = np.allclose(trans, want_a, atol=1e-6) and np.allclose(got_end, want_b, atol=1e-6)
                flipped = np.allclose(trans, want_b, atol=1e-6) and np.allclose(got_end, want_a, atol=1e-6)
                assert same or flipped, spec.name
            g += 1
    assert g == len(sk.GEOM_NAMES)


def _motion(T=20):
    q = np.zeros((T, sk.QPOS_DIM))
    q[:, 3] = 1.0
    q[:, 2] = 0.89
    q[:, 1] = np.linspace(0, 0.5, T)
    return motion_from_qpos("rec_test", 30.0, q, contact=np.arange(T) > T // 2)


def test_preview_recording_verifies_and_has_every_entity(tmp_path):
    motion = _motion()
    crate = ObjectSpec("crate", "other", (Box((0, 0, 0.2), (0.2, 0.2, 0.2)), Box((0, -0.2, 0.6), (0.2, 0.03, 0.2))), 0.4)
    layout = Layout((Slot("crate", Placement(0.0, 1.0, 0.5)), Slot(None)))
    path = write_preview_recording(tmp_path / "r.rrd", motion, layout, {"crate": crate},
                                   {"estimate": motion.contact, "gt": ~motion.contact})
    result = rrd_verify(path)
    assert result.returncode == 0, result.stderr
    rows = rrd_rows(path)
    T = motion.num_frames
    for entity in ("geoms/spheres", "geoms/capsules", "geoms/boxes", "skeleton"):
        assert rows[f"/world/reference/{entity}"] == T
    assert rows["/series/contact/estimate"] == T and rows["/series/contact/gt"] == T
    assert "/world/objects/slot0_crate" in rows and not any("slot1" in e for e in rows)


def test_preview_recording_rejects_bad_labels(tmp_path):
    with pytest.raises(InferactError, match="shape"):
        write_preview_recording(tmp_path / "bad.rrd", _motion(), None, None, {"x": np.zeros(3, bool)})
    with pytest.raises(InferactError, match="not among"):
        write_preview_recording(tmp_path / "bad2.rrd", _motion(), Layout((Slot("crate"),)), {})


def test_comparison_recording_holds_one_entity_tree_per_method(tmp_path):
    from inferact.scene.catalogue import builtin_objects
    from inferact.viz.compare_recording import write_comparison_recording

    objects = {o.name: o for o in builtin_objects()}
    ref = _motion(30).qpos
    sim_a, sim_b = ref[:18].copy(), ref.copy()  # method A's rollout fell after 18 frames
    sim_b[:, 0] += 0.1
    lay = Layout((Slot("chair_dining", Placement(0.0, 1.0, 3.1)),))
    panels = [("reference", "reference", ref, lay), ("summon_physics", "SUMMON in physics", sim_a, lay),
              ("inferact", "INFERACT", sim_b, Layout((Slot("armchair", Placement(0.2, 1.1, 3.0)),)))]
    path = write_comparison_recording(tmp_path / "comparison.rrd", "rec_test", panels, objects, 30.0)
    result = rrd_verify(path)
    assert result.returncode == 0, result.stderr
    rows = rrd_rows(path)
    trees = {e.split("/")[2] for e in rows if e.startswith("/world/") and e.count("/") >= 3}
    assert trees == {"reference", "summon_physics", "inferact"}
    for key, _, qpos, layout in panels:
        assert rows[f"/world/{key}/character/geoms/capsules"] == len(qpos)  # one row per frame, one timeline
        assert f"/world/{key}/objects/slot0_{layout.slots[0].object}" in rows
    assert "/world/reference/character/skeleton" in rows and "/world/inferact/character/skeleton" not in rows
    assert not list(tmp_path.glob(".*.tmp"))
