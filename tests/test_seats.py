"""Where on a seat the pose prior puts the pelvis (inferact.scene.seats, prior.seat_depth)."""

import dataclasses

import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.layout.config import LayoutConfig, PriorConfig
from inferact.scene.catalogue import builtin_objects
from inferact.scene.seats import rest_point, rest_points, seat_front

OBJECTS = {o.name: o for o in builtin_objects()}


def test_seat_front_is_the_front_edge_of_the_seat_box_and_its_underside():
    front, under = seat_front(OBJECTS["sofa_three_seat"])
    assert front == pytest.approx(0.45) and under == pytest.approx(0.08, abs=0.01)  # a cushion block down to its feet
    front, under = seat_front(OBJECTS["chair_kitchen"])
    assert front == pytest.approx(0.23) and under > 0.4  # a thin slab on legs


def test_a_deep_seat_rests_the_pelvis_near_its_front_and_a_shallow_one_at_its_middle():
    sofa, chair = OBJECTS["sofa_three_seat"], OBJECTS["chair_kitchen"]
    front = seat_front(sofa)[0]
    # the middle of the sofa's 0.7 m cushion is 0.35 m behind the edge; with a 0.3 m band, 0.15 m
    assert front - sofa.support_center[1] == pytest.approx(0.35)
    assert front - rest_point(sofa, 0.3)[1] == pytest.approx(0.15)
    assert rest_point(sofa, 0.3)[0] == sofa.support_center[0]
    # a seat no deeper than the band keeps its support centre
    assert rest_point(chair, 0.6) == pytest.approx(chair.support_center)
    # None is the paper's reading: every object's support centre
    assert np.allclose(rest_points(builtin_objects(), None), [o.support_center for o in builtin_objects()])


def test_a_deep_table_rests_the_pelvis_behind_its_front_edge_and_a_bed_at_its_middle():
    table = OBJECTS["coffee_table"]
    front = seat_front(table)[0]
    assert front - table.support_center[1] == pytest.approx(0.30)  # a 0.6 m deep top
    assert front - rest_point(table, 0.3)[1] == pytest.approx(0.15)
    for o in builtin_objects():
        if o.category == "bed":
            assert rest_point(o, 0.3) == pytest.approx(o.support_center), o.name


def test_rest_by_pose_puts_a_sitter_at_a_beds_front_and_a_lier_at_its_middle():
    """prior.rest_by_pose: a sitting cluster is compared with every object's front rest point, beds included (the
    daybed, lying along x, is sat on from its long +y side), a lying cluster with every object's support centre."""
    from inferact.layout.config import resolve_config
    from inferact.layout.dual import setup

    daybed = next(o for o in builtin_objects() if o.name == "daybed")
    front = seat_front(daybed)[0]
    assert rest_point(daybed, 0.3) == pytest.approx(daybed.support_center)
    assert front - rest_point(daybed, 0.3, beds=True)[1] == pytest.approx(0.15)
    base = resolve_config(LayoutConfig(motions=("proc:sit:0.45",)), 32)
    on = dataclasses.replace(base, prior=dataclasses.replace(base.prior, seat_depth=0.3, rest_by_pose=True))
    st = setup(on)
    i = [o.name for o in st.objects].index("daybed")
    assert front - st.prior_points[i, 1] == pytest.approx(0.15)
    assert np.allclose(st.lying_prior_points, [o.support_center for o in st.objects])
    assert setup(base).lying_prior_points is None


def test_the_layout_loop_compares_the_pelvis_with_the_rest_points():
    from inferact.layout.config import resolve_config
    from inferact.layout.dual import setup

    base = resolve_config(LayoutConfig(motions=("proc:sit:0.45",)), 32)
    deep = dataclasses.replace(base, prior=dataclasses.replace(base.prior, seat_depth=0.3))
    st = setup(base)
    i = [o.name for o in st.objects].index("sofa_three_seat")
    assert st.prior_points[i, 1] == pytest.approx(0.10)
    assert setup(deep).prior_points[i, 1] == pytest.approx(0.30)


def test_an_out_of_range_seat_depth_is_a_one_line_error():
    cfg = LayoutConfig(prior=PriorConfig(seat_depth=-0.1))
    with pytest.raises(InferactError, match="prior.seat_depth"):
        cfg.validate()


def test_a_preset_may_set_the_prior(monkeypatch):
    from inferact.layout import config as layout_config

    monkeypatch.setitem(layout_config.PRESET_LOOP, "cpu", {**layout_config.PRESET_LOOP["cpu"], "prior": {"seat_depth": 0.25}})
    cfg = layout_config.resolve_config(LayoutConfig(preset="cpu"), 32)
    assert cfg.prior.seat_depth == 0.25 and cfg.prior.alpha == PriorConfig().alpha
