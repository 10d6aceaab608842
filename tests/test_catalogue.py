"""Built-in catalogue: 32 objects, proxies consistent with support heights, lookups, folder sources, CLI."""

import json

import numpy as np
import pytest

from inferact.cli import main
from inferact.errors import InferactError
from inferact.scene.catalogue import (
    builtin_objects,
    get_object,
    load_object_json,
    load_objects,
    object_index,
    save_object_json,
    spec_from_dict,
    spec_to_dict,
)
from inferact.scene.mesh_import import box_downward_hits
from inferact.scene.types import CATEGORIES, MAX_BOXES

OBJECTS = builtin_objects()
BY_NAME = {o.name: o for o in OBJECTS}


def by_category(cat):
    return [o for o in OBJECTS if o.category == cat]


def test_exactly_32_unique_objects_in_every_category():
    assert len(OBJECTS) == 32
    assert len(BY_NAME) == 32
    assert {o.category for o in OBJECTS} == set(CATEGORIES)
    assert builtin_objects() is OBJECTS  # cached, so the index order is stable


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.name)
def test_proxy_is_in_the_object_frame_and_support_is_a_box_top(obj):
    assert 1 <= len(obj.boxes) <= MAX_BOXES
    lo, hi = obj.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9), "object must stand on the floor"
    assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-6), "footprint must be centred"
    assert all(min(b.half_size) > 0 for b in obj.boxes)
    # A downward ray at the support centre lands on the support surface.
    hit = box_downward_hits(obj.boxes, np.array([obj.support_center]), 5.0)[0]
    assert hit == pytest.approx(obj.support_height, abs=1e-3)
    tops = [b.center[2] + b.half_size[2] for b in obj.boxes]
    assert min(abs(t - obj.support_height) for t in tops) < 1e-9, "support must be exactly a box top"


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.name)
def test_render_mesh_matches_the_proxy(obj):
    mesh = obj.mesh_factory()
    assert len(mesh.faces) > 0
    lo, hi = obj.bounds
    mlo, mhi = mesh.bounds
    assert mlo[2] >= -1e-6
    assert np.all(mlo[:2] >= lo[:2] - 0.1) and np.all(mhi[:2] <= hi[:2] + 0.1)
    assert mhi[2] >= obj.support_height - 1e-6
    assert mhi[2] <= hi[2] + 0.7  # the planter's shrub is the tallest extra


def test_required_affordance_ranges():
    chairs = by_category("chair")
    seats = sorted(c.support_height for c in chairs)
    assert seats[0] <= 0.40 and seats[-1] >= 0.50 and all(0.38 <= s <= 0.52 for s in seats)
    assert len(set(np.round(seats, 3))) >= 5
    armchairs = [c for c in chairs if c.name.startswith("armchair")]
    assert len(armchairs) >= 2
    for c in chairs:
        back = c.bounds[1][2] - c.support_height
        assert 0.3 <= back <= 0.5, c.name
    stools = {s.name: s.support_height for s in by_category("stool")}
    assert 0.22 <= stools["footstool"] <= 0.28
    assert 0.72 <= stools["bar_stool"] <= 0.78
    assert stools["stool"] == pytest.approx(0.45, abs=0.01)
    assert all(0.34 <= s.support_height <= 0.45 for s in by_category("sofa"))
    assert min(s.support_height for s in by_category("sofa")) == pytest.approx(0.34)
    tops = [t.support_height for t in by_category("table")]
    assert 0.625 in tops and 0.725 in tops
    assert BY_NAME["coffee_table"].support_height == pytest.approx(0.45, abs=0.02)
    low = BY_NAME["mattress_floor"]
    assert 0.15 <= low.support_height <= 0.20
    assert low.footprint[0] > 1.5 * low.footprint[1], "low bed's long axis is x"
    normal = [b for b in by_category("bed") if b.support_height > 0.3]
    assert len(normal) >= 2 and all(0.45 <= b.support_height <= 0.6 for b in normal)
    for name in ("crate", "rock", "fountain_rim", "planter", "low_wall"):
        assert BY_NAME[name].category == "other"
    assert any(0.3 <= o.support_height <= 0.6 and o.name.startswith(("crate", "vault")) for o in OBJECTS)
    # A fountain rim is a ring: the middle is low, the rim is at the support height.
    rim = BY_NAME["fountain_rim"]
    mid = box_downward_hits(rim.boxes, np.array([[0.5, 0.0]]), 5.0)[0]
    assert mid < rim.support_height - 0.2


def test_lookup_and_index():
    assert object_index("chair_low") == 0
    assert object_index("low_wall") == 31
    assert get_object("sofa") is BY_NAME["sofa"]
    for i, o in enumerate(OBJECTS):
        assert object_index(o.name) == i
    with pytest.raises(InferactError, match="did you mean.*armchair"):
        get_object("armchiar")
    with pytest.raises(InferactError, match="unknown object 'zzz'"):
        object_index("zzz")


def test_object_json_round_trip(tmp_path):
    spec = BY_NAME["armchair"]
    back = spec_from_dict(json.loads(json.dumps(spec_to_dict(spec))))
    assert back.boxes == spec.boxes
    assert back.support_height == spec.support_height and back.support_center == spec.support_center
    save_object_json(spec, tmp_path / "a.json")
    assert load_object_json(tmp_path / "a.json").boxes == spec.boxes


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"category": "lamp"}, "category 'lamp'"),
        ({"boxes": []}, "1 to 8 boxes"),
        ({"support_height": float("nan")}, "NaN"),
        ({"nmae": "x"}, "unknown key 'nmae'"),
        ({"boxes": [{"center": [0, 0, 0.2], "half_size": [0.1, -0.1, 0.2]}]}, "positive"),
    ],
)
def test_object_json_validation(patch, match):
    data = spec_to_dict(BY_NAME["crate"]) | patch
    with pytest.raises(InferactError, match=match):
        spec_from_dict(data)


def test_load_objects_sources(tmp_path):
    assert load_objects("builtin") is OBJECTS
    with pytest.raises(InferactError, match="neither 'builtin' nor a folder"):
        load_objects(str(tmp_path / "missing"))
    with pytest.raises(InferactError, match="no .json"):
        load_objects(str(tmp_path))
    save_object_json(BY_NAME["crate"], tmp_path / "crate.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InferactError, match="not valid JSON"):
        load_objects(str(tmp_path))
    (tmp_path / "bad.json").unlink()
    save_object_json(BY_NAME["crate_low"], tmp_path / "sub_crate.json")
    objs = load_objects(str(tmp_path))
    assert [o.name for o in objs] == ["crate", "crate_low"]
    save_object_json(BY_NAME["crate"], tmp_path / "dup.json")
    with pytest.raises(InferactError, match="two objects"):
        load_objects(str(tmp_path))


def test_cli_list_table_and_json(capsys):
    assert main(["objects", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 33  # header + 32 rows
    assert lines[1].split()[:3] == ["0", "chair_low", "chair"]
    assert main(["objects", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 32 and [r["index"] for r in rows] == list(range(32))
    assert rows[16]["name"] == "table" and rows[16]["support_height"] == 0.625
    assert rows[16]["size"] == [1.5, 1.0, 0.625] and rows[16]["boxes"] == 5


def test_cli_unknown_object_is_one_line_exit_2(capsys):
    assert main(["objects", "show", "sofaa"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown object 'sofaa'") and "\n" not in err
    assert main(["objects", "show", "sofa"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "sofa"
