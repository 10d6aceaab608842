"""Layout JSON files: round trip and one-line errors for every kind of bad input."""

import json

import pytest

from inferact.errors import InferactError
from inferact.scene.layout_io import layout_from_dict, load_layout, save_layout
from inferact.scene.types import Layout, Placement, Slot


def write(tmp_path, data, name="layout.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_round_trip(tmp_path):
    layout = Layout((Slot("armchair", Placement(0.1, 0.9, 3.14159)), Slot(None, Placement(0.0, 0.0, 0.0)), Slot("table", Placement(-2.0, 1.5, 0.5))))
    save_layout(layout, tmp_path / "l.json")
    assert load_layout(tmp_path / "l.json") == layout
    data = json.loads((tmp_path / "l.json").read_text())
    assert data["slots"][1] == {"object": None, "x": 0.0, "y": 0.0, "yaw": 0.0}


def test_missing_yaw_defaults_to_zero_and_ints_are_accepted(tmp_path):
    layout = load_layout(write(tmp_path, {"slots": [{"object": "sofa", "x": 1, "y": 0}]}))
    assert layout.slots[0] == Slot("sofa", Placement(1.0, 0.0, 0.0))
    assert load_layout(write(tmp_path, {"slots": []})) == Layout(())
    assert load_layout(write(tmp_path, {"slots": [{"object": None}]})) == Layout((Slot(None, Placement(0.0, 0.0, 0.0)),))


@pytest.mark.parametrize("slot, key", [({"object": "sofa", "y": 1.0}, "x"), ({"object": "sofa", "x": 1.0}, "y")])
def test_missing_position_is_an_error_not_zero(tmp_path, slot, key):
    with pytest.raises(InferactError, match=f'slot 0: missing key "{key}"'):
        load_layout(write(tmp_path, {"slots": [slot]}))


@pytest.mark.parametrize(
    "content, match",
    [
        ({"slots": [{"object": "armchiar", "x": 0, "y": 0, "yaw": 0}]}, r"unknown object 'armchiar' \(did you mean armchair"),
        ('{"slots": [{"object": "sofa", "x": NaN}]}', "slot 0: x is nan"),
        ('{"slots": [{"object": "sofa", "x": 0, "y": 0, "yaw": Infinity}]}', "slot 0: yaw is inf"),
        ({"slots": [{"object": "sofa", "x": 0, "y": 25.0}]}, "y=25 m is more than 20 m"),
        ({"slots": [{"object": "sofa", "x": -20.5, "y": 0}]}, "x=-20.5 m"),
        ({"slots": [{"object": None}] * 4}, "4 slots but at most 3"),
        ('{"slots": [', "not valid JSON"),
        ({"slots": [{"obj": "sofa", "x": 0}]}, r"unknown key 'obj' \(did you mean object"),
        ({"slots": [{"x": 0}]}, 'missing key "object"'),
        ({"slot": []}, "unknown key 'slot'"),
        ([1, 2], "expected"),
        ({"slots": {"object": "sofa"}}, "slots must be a list"),
        ({"slots": [{"object": "sofa", "x": "1.0"}]}, "x must be a number"),
        ({"slots": [{"object": "sofa", "x": True}]}, "x must be a number"),
        ({"slots": [{"object": 3}]}, "name string or null"),
        ({"slots": ["sofa"]}, "slot 0 must be an object"),
    ],
)
def test_bad_layouts_are_one_line_errors(tmp_path, content, match):
    with pytest.raises(InferactError, match=match) as info:
        load_layout(write(tmp_path, content))
    assert "\n" not in str(info.value)
    assert "layout.json" in str(info.value)


def test_missing_file_and_custom_limits(tmp_path):
    with pytest.raises(InferactError, match="cannot read layout"):
        load_layout(tmp_path / "nope.json")
    two = {"slots": [{"object": "sofa", "x": 0, "y": 0}, {"object": "table", "x": 1, "y": 0}]}
    with pytest.raises(InferactError, match="at most 1"):
        load_layout(write(tmp_path, two), max_slots=1)
    from inferact.scene.catalogue import builtin_objects

    only_sofa = tuple(o for o in builtin_objects() if o.name == "sofa")
    with pytest.raises(InferactError, match="unknown object 'table'"):
        layout_from_dict(two, objects=only_sofa)


def test_save_refuses_non_finite(tmp_path):
    with pytest.raises(InferactError, match="slot 0 has x=nan"):
        save_layout(Layout((Slot("sofa", Placement(float("nan"), 0.0, 0.0)),)), tmp_path / "x.json")
