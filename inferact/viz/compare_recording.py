"""One Rerun recording comparing methods on a motion: the reference and each method's simulated motion and scene.

Every panel gets its own entity tree ``world/<key>/`` (``character/`` its humanoid's geoms,
``objects/`` its scene), all on the same ``frame`` / ``time`` timelines, and the blueprint
shows one 3-D view per panel side by side, so scrubbing the timeline moves every method at
once. A rollout that fell early simply stops; the others go on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from inferact.errors import InferactError
from inferact.scene.types import Layout, ObjectSpec
from inferact.viz.recording import REFERENCE_COLOR, SIM_COLOR, log_character, log_objects, open_recording

Panel = tuple[str, str, np.ndarray, "Layout | None"]
"""(entity key, label shown on the view, qpos (T, 35), layout)."""


def comparison_blueprint(panels: Sequence[Panel]) -> rrb.Blueprint:
    """One 3-D view per panel, side by side, named by the panel's label."""
    views = [rrb.Spatial3DView(origin=f"/world/{key}", name=label) for key, label, _, _ in panels]
    return rrb.Blueprint(rrb.Horizontal(*views), collapse_panels=True)


def write_comparison_recording(path: str | Path, motion: str, panels: Sequence[Panel], objects: Mapping[str, ObjectSpec],
                               fps: float) -> Path:
    """Write the comparison ``.rrd`` of ``panels`` (the first is drawn as the reference ghost with its skeleton)."""
    if not panels:
        raise InferactError("a comparison recording needs at least one panel")
    keys = [key for key, _, _, _ in panels]
    if len(set(keys)) != len(keys) or any("/" in k or not k for k in keys):
        raise InferactError(f"comparison panels need distinct entity keys without '/', got {keys}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    rec = open_recording(tmp, app_id="inferact_compare", blueprint=comparison_blueprint(panels))
    try:
        rec.send_recording_name(f"{motion}: {', '.join(label for _, label, _, _ in panels)}")
        for i, (key, label, qpos, layout) in enumerate(panels):
            rec.log(f"world/{key}", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            log_objects(rec, layout, objects, entity=f"world/{key}/objects")
            reference = i == 0
            log_character(rec, f"{key}/character", qpos, fps, color=REFERENCE_COLOR if reference else SIM_COLOR,
                          skeleton=reference)
    finally:
        rec.flush()
        rec.disconnect()
    tmp.replace(path)
    return path
