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


def test_implied_bed_leaves_the_legs_out_and_the_lying_body_on(shared_data):
    """lie_down and lie_down_2 stand beside the bed with a foot where a catalogue mattress, centred under
    the lying body, would be (8-13 cm deep in it at the crop's first frame); the bed slides sideways."""
    import numpy as np

    from inferact.motion.contact import estimate_contacts
    from inferact.motion.crop import POSE_LIE
    from inferact.scene.implied import _in_box_frame, legs_inside, support_box

    objects = {o.name: o for o in builtin_objects()}
    for name in ("lie_down", "lie_down_2"):
        motion = load_motion_spec(str(shared_data / "motions" / f"{name}.npy"), 30.0, "auto")
        (slot,) = implied_clip_layout(motion, tuple(objects.values())).slots
        spec = objects[slot.object]
        estimate = estimate_contacts(motion)
        lying = estimate.frames & (np.asarray(estimate.pose) == POSE_LIE)
        # the foot's envelope is a 0.14 m reach all round the ankle; the pelvis limit of lie_down's slide
        # leaves it under 1 cm into the side while the person sits on the edge
        inside, _, _ = legs_inside(spec, slot.placement, motion, ~lying, clearance=-0.02)
        assert not inside.any(), (name, int(inside.sum()))
        box = support_box(spec)
        pelvis = _in_box_frame(motion.body_pos[lying, 0, :2], slot.placement, box)
        assert np.all(np.abs(pelvis) < np.asarray(box.half_size[:2])), name  # the lying pelvis is over the bed


def test_a_bed_over_a_standing_foot_slides_off_it():
    import numpy as np

    from inferact.character import skeleton as sk
    from inferact.motion.derive import motion_from_qpos
    from inferact.scene.implied import LEG_CLEARANCE, _FOOT_REACH, clear_legs
    from inferact.scene.types import Placement

    bed = {o.name: o for o in builtin_objects()}["mattress_floor"]
    stand = load_motion_spec("proc:sit:0.45", 30.0, "none")
    motion = motion_from_qpos("stand", 30.0, np.repeat(stand.qpos[:1], 10, 0))
    ankles = motion.body_pos[0, [sk.BODY_NAMES.index("right_foot"), sk.BODY_NAMES.index("left_foot")]]
    # a bed (yaw 0: long axis along x) whose -y side is 0.1 m past the ankles
    half_y = bed.boxes[0].half_size[1]
    placement = Placement(float(ankles[:, 0].mean()), float(ankles[:, 1].min()) - 0.1 + half_y, 0.0)
    lying = np.zeros(10, bool)
    moved = clear_legs(bed, placement, motion, lying)
    assert moved.x == placement.x and moved.yaw == placement.yaw
    assert moved.y - half_y >= float(ankles[:, 1].max()) + _FOOT_REACH + LEG_CLEARANCE - 1e-6  # slid clear, to +y
    assert clear_legs(bed, moved, motion, lying) == moved  # already clear: unchanged
