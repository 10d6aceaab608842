"""--layout auto: a real clip's implied object, read off its contact estimate's pose labels."""

import pytest

from inferact.rl.tracker import implied_clip_layout, load_motion_spec
from inferact.scene.catalogue import builtin_objects


@pytest.mark.data
def test_real_sitting_clip_implies_a_seat(shared_data):
    motion = load_motion_spec(str(shared_data / "motions" / "armchair.npy"), 30.0, "auto")
    objects = {o.name: o for o in builtin_objects()}
    (slot,) = implied_clip_layout(motion, tuple(objects.values())).slots
    assert objects[slot.object].category == "chair"


@pytest.mark.data
def test_real_walking_clip_implies_nothing(shared_data):
    motion = load_motion_spec(str(shared_data / "motions" / "walk.npy"), 30.0, "auto")
    assert implied_clip_layout(motion, tuple(builtin_objects())).slots == ()


@pytest.mark.data
def test_real_lying_clip_implies_a_bed_although_it_sits_first(shared_data):
    motion = load_motion_spec(str(shared_data / "motions" / "lie_down.npy"), 30.0, "auto")
    objects = {o.name: o for o in builtin_objects()}
    (slot,) = implied_clip_layout(motion, tuple(objects.values())).slots
    assert objects[slot.object].category == "bed"
