"""Writes ASE SkeletonMotion ``.npy`` files: synthetic input clips for the motion loading and CLI tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inferact.character import skeleton as sk
from inferact.motion.ase import local_rotations_from_qpos


def write_skeleton_motion(path: str | Path, qpos: np.ndarray, fps: float) -> None:
    """Write a humanoid qpos track as an ASE SkeletonMotion ``.npy`` (same layout as the poselib files)."""
    from collections import OrderedDict

    local = local_rotations_from_qpos(qpos).astype(np.float32)
    tree = OrderedDict(
        node_names=list(sk.BODY_NAMES),
        parent_indices={"arr": np.array(sk.BODY_PARENTS, dtype=np.int64), "context": {"dtype": "int64"}},
        local_translation={"arr": sk.BODY_OFFSETS.astype(np.float32), "context": {"dtype": "float32"}},
    )
    T = len(qpos)
    data = OrderedDict(
        rotation={"arr": local, "context": {"dtype": "float32"}},
        root_translation={"arr": np.asarray(qpos[:, :3], dtype=np.float32), "context": {"dtype": "float32"}},
        global_velocity={"arr": np.zeros((T, sk.NUM_BODIES, 3), np.float32), "context": {"dtype": "float32"}},
        global_angular_velocity={"arr": np.zeros((T, sk.NUM_BODIES, 3), np.float32), "context": {"dtype": "float32"}},
        skeleton_tree=tree,
        is_local=True,
        fps=fps,
        __name__="SkeletonMotion",
    )
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.save(path, data, allow_pickle=True)
