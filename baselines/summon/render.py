"""Top-view picture of a SUMMON result: body points, contact points, placed (and ground-truth) boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inferact.motion.motion import Motion
from inferact.scene.placement import box_world_poses
from inferact.scene.types import ObjectSpec, Placement


def _box_corners_xy(center: np.ndarray, half: np.ndarray, rot: np.ndarray) -> np.ndarray:
    sx, sy = half[0], half[1]
    local = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0], [-sx, -sy, 0]])
    return (local @ rot.T + center)[:, :2]


def render_top_view(
    path: str | Path,
    body_points: np.ndarray,
    contact_points: np.ndarray,
    placed: list[tuple[ObjectSpec, Placement]],
    motion: Motion | None = None,
    title: str = "",
) -> Path:
    """Write a PNG: body points of every frame (grey), contact points (red), placed boxes (blue), GT boxes (green, dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6), dpi=110)
    pts = body_points.reshape(-1, 3)
    step = max(1, len(pts) // 20000)
    ax.scatter(pts[::step, 0], pts[::step, 1], s=0.3, c="0.6", alpha=0.3, linewidths=0, label="body (all frames)")
    if len(contact_points):
        ax.scatter(contact_points[:, 0], contact_points[:, 1], s=6, c="tab:red", label="contact points")
    for i, (spec, pl) in enumerate(placed):
        centers, half, rot = box_world_poses(spec, pl)
        for j, (c, h) in enumerate(zip(centers, half)):
            xy = _box_corners_xy(c, h, rot)
            ax.plot(xy[:, 0], xy[:, 1], c="tab:blue", lw=1.2, label=spec.name if j == 0 else None)
        ax.arrow(pl.x, pl.y, 0.25 * -np.sin(pl.yaw), 0.25 * np.cos(pl.yaw), color="tab:blue", width=0.01)  # front = +y
    for gt in (motion.layout if motion is not None else []):
        rot = np.array([[np.cos(gt.yaw), -np.sin(gt.yaw), 0], [np.sin(gt.yaw), np.cos(gt.yaw), 0], [0, 0, 1]])
        xy = _box_corners_xy(np.array([gt.x, gt.y, 0]), np.array(gt.size) / 2, rot)
        ax.plot(xy[:, 0], xy[:, 1], c="tab:green", ls="--", lw=1.2, label=f"ground truth ({gt.category})")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
