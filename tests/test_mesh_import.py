"""Mesh import: frames, URDF transforms, box fitting quality, bad input, and every shared-data mesh."""

import json
import math

import numpy as np
import pytest
import trimesh

from inferact.cli import main
from inferact.errors import InferactError
from inferact.scene.catalogue import load_objects
from inferact.scene.mesh_import import MAX_BOXES, box_downward_hits, import_mesh


def chair_mesh(seat=0.45, offset=(0.3, -0.2, 0.1), back_at_plus_y=False) -> trimesh.Trimesh:
    """A 0.46 x 0.5 chair (seat, backrest, four legs) moved away from the origin."""
    sy = 1 if back_at_plus_y else -1
    parts = [trimesh.creation.box(extents=(0.46, 0.45, 0.05), transform=trimesh.transformations.translation_matrix((0, -sy * 0.025, seat - 0.025)))]
    parts.append(trimesh.creation.box(extents=(0.46, 0.05, 0.45), transform=trimesh.transformations.translation_matrix((0, sy * 0.225, seat + 0.2))))
    for x in (-0.2, 0.2):
        for y in (-0.22, 0.22):
            parts.append(trimesh.creation.box(extents=(0.04, 0.04, seat - 0.05), transform=trimesh.transformations.translation_matrix((x, y, (seat - 0.05) / 2))))
    mesh = trimesh.util.concatenate(parts)
    mesh.apply_translation(offset)
    return mesh


def test_obj_chair_goes_to_the_project_frame(tmp_path):
    path = tmp_path / "my_chair.obj"
    chair_mesh().export(path)
    res = import_mesh(path)
    spec = res.spec
    assert spec.name == "my_chair" and spec.category == "chair"
    assert 1 <= len(spec.boxes) <= MAX_BOXES
    lo, hi = spec.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)
    assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=0.011)
    assert np.allclose(hi - lo, (0.46, 0.5, 0.9), atol=0.03)
    assert res.support_height_mesh == pytest.approx(0.45, abs=0.005)
    assert res.support_height_proxy == pytest.approx(res.support_height_mesh, abs=1e-6)
    assert res.iou >= 0.6
    # The seat is a box top at the support height under the support centre.
    hit = box_downward_hits(spec.boxes, np.array([spec.support_center]), 0.9)[0]
    assert hit == pytest.approx(spec.support_height, abs=1e-3)
    # Render mesh is in the same frame.
    mlo, mhi = spec.mesh_factory().bounds
    assert mlo[2] == pytest.approx(0.0, abs=1e-9) and np.allclose((mlo[:2] + mhi[:2]) / 2, 0, atol=1e-9)


def test_backrest_at_plus_y_is_turned_to_face_plus_y(tmp_path):
    path = tmp_path / "chair_backwards.obj"
    chair_mesh(back_at_plus_y=True).export(path)
    spec = import_mesh(path).spec
    tallest = max(spec.boxes, key=lambda b: b.center[2] + b.half_size[2])
    assert tallest.center[1] < -0.1, "backrest must end up at -y (front faces +y)"
    assert spec.support_center[1] > -0.1


def test_urdf_origins_scales_and_y_up_rotation(tmp_path):
    trimesh.creation.box(extents=(1, 1, 1)).export(tmp_path / "unit.obj")
    # A 1.2 x 0.6 slab 0.05 thick at 0.5 m on one leg; the top is a y-up part the URDF rotates to z-up.
    urdf = tmp_path / "desk_table.urdf"
    urdf.write_text(
        """<robot name="t"><link name="base">
        <visual><origin xyz="0 0 0.5" rpy="1.5707963 0 0"/><geometry><mesh filename="unit.obj" scale="1.2 0.05 0.6"/></geometry></visual>
        <visual><origin xyz="0 0 0.2375"/><geometry><mesh filename="unit.obj" scale="0.1 0.1 0.475"/></geometry></visual>
        </link></robot>"""
    )
    res = import_mesh(urdf)
    assert res.spec.category == "table" and res.spec.name == "desk_table"
    lo, hi = res.spec.bounds
    assert hi[2] == pytest.approx(0.525, abs=0.015)
    assert hi[0] - lo[0] == pytest.approx(1.2, abs=0.05) and hi[1] - lo[1] == pytest.approx(0.6, abs=0.05)
    assert res.support_height_mesh == pytest.approx(0.525, abs=0.003)
    assert abs(res.support_height_proxy - res.support_height_mesh) < 0.02


def test_glb_is_converted_from_y_up(tmp_path):
    box = trimesh.creation.box(extents=(0.5, 0.3, 0.8))  # 0.3 tall along glTF's up axis (y)
    path = tmp_path / "crate.glb"
    trimesh.Scene(box).export(path)
    spec = import_mesh(path, category="other").spec
    lo, hi = spec.bounds
    assert hi[2] - lo[2] == pytest.approx(0.3, abs=1e-6)
    assert hi[0] - lo[0] == pytest.approx(0.5, abs=1e-6) and hi[1] - lo[1] == pytest.approx(0.8, abs=1e-6)
    assert spec.support_height == pytest.approx(0.3, abs=0.005)


def test_max_boxes_and_fill_options(tmp_path):
    path = tmp_path / "chair.obj"
    chair_mesh().export(path)
    two = import_mesh(path, max_boxes=2, fill="solid")
    assert len(two.spec.boxes) <= 2 and two.fill == "solid"
    hf = import_mesh(path, fill="heightfield")
    assert hf.fill == "heightfield" and hf.iou > 0.8
    with pytest.raises(InferactError, match="max_boxes=9"):
        import_mesh(path, max_boxes=9)
    with pytest.raises(InferactError, match="unknown category 'lamp'"):
        import_mesh(path, category="lamp")


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("garbage.obj", "this is not a mesh\nv 1 2\nf 9 9 9\n", "cannot read mesh|no triangles"),
        ("empty.obj", "", "no triangles"),
        ("bad.glb", "garbage", "cannot read mesh"),
        ("model.stl", "solid x\nendsolid x\n", "unsupported mesh type .stl"),
        ("broken.urdf", "<robot><link", "cannot parse URDF"),
        ("missing.urdf", '<robot name="r"><link name="l"><visual><geometry><mesh filename="gone.obj"/></geometry></visual></link></robot>',
         "references missing mesh 'gone.obj'"),
        ("nogeom.urdf", '<robot name="r"><link name="l"/></robot>', "no visual or collision geometry"),
        ("flat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "flat or degenerate"),
        ("huge.obj", "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 0 0 100\nf 1 2 3\nf 1 2 4\n", "centimetres"),
    ],
)
def test_bad_input_is_one_line_error(tmp_path, name, content, match):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(InferactError, match=match) as info:
        import_mesh(path)
    assert "\n" not in str(info.value)


def test_missing_file_error(tmp_path):
    with pytest.raises(InferactError, match="does not exist"):
        import_mesh(tmp_path / "nope.obj")


def test_cli_import_json_out_and_reload(tmp_path, capsys):
    mesh_path = tmp_path / "stool.obj"
    chair_mesh(seat=0.5).export(mesh_path)
    out = tmp_path / "objs" / "stool.json"
    assert main(["objects", "import", str(mesh_path), "--category", "stool", "--json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["category"] == "stool" and summary["boxes"] <= 8
    assert abs(summary["support_height_mesh"] - 0.5) < 0.005
    assert abs(summary["support_height_proxy"] - summary["support_height_mesh"]) < 0.02
    (spec,) = load_objects(str(out.parent))
    assert spec.name == "stool" and spec.support_height == pytest.approx(summary["support_height_mesh"], abs=1e-4)
    assert len(spec.mesh_factory().faces) > 0  # the JSON remembers the source mesh and its transform
    assert main(["objects", "import", str(tmp_path / "gone.obj")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: mesh file") and "\n" not in err


def test_folder_source_imports_meshes_but_not_urdf_parts(tmp_path):
    trimesh.creation.box(extents=(1, 1, 1)).export(tmp_path / "unit.obj")
    (tmp_path / "crate.urdf").write_text(
        '<robot name="c"><link name="l"><visual><origin xyz="0 0 0.2"/><geometry><mesh filename="unit.obj" scale="0.4 0.4 0.4"/></geometry></visual></link></robot>'
    )
    chair_mesh().export(tmp_path / "chair.obj")
    objs = load_objects(str(tmp_path))
    assert sorted(o.name for o in objs) == ["chair", "crate"]


# ----------------------------------------------------------------------------- shared data

SHARED_MESHES = [f"chairs_3dfuture/{i}/geom/mesh.obj" for i in (
    "0e874d17-37e5-372a-9be9-5ca5a3b1aa00", "1143ecc3-183c-4596-a029-28afcb3e049d", "1364c692-6365-4fdd-9bb2-dc250d0a82da",
    "23aeb441-8914-3497-b5f5-3d834a0d45d2", "27059911-89f4-3e78-a511-4c9b8cf51fb3", "29c5de3d-a397-357f-90e3-47690adf12c1",
    "3fb272ad-8d57-3632-b82b-4da71a5350f6", "549eba4e-2479-34ae-9f50-1f8a09e64d7c", "6ba321a3-429a-4e70-9926-0a3c57d3d817",
    "7f01f41c-15df-3ba7-aebc-d404ad8583dd", "9706_stool_wood")] + ["sofa/sofa.urdf", "bed/bed.urdf", "table/table.urdf", "table/table_tall.urdf"]
EXPECTED_SUPPORT = {  # from the data README (table_tall's legs float 1.5 cm, so its top is 0.71 above the lowest point)
    "sofa": (0.31, 0.37), "bed": (0.70, 0.78), "table": (0.62, 0.63), "table_tall": (0.70, 0.73), "9706_stool_wood": (0.38, 0.55),
}


@pytest.fixture(scope="session")
def shared_imports(shared_data):
    """Import every shared mesh once per session (about 1 s each)."""
    objects = shared_data / "objects"
    return {rel: import_mesh(objects / rel) for rel in SHARED_MESHES if (objects / rel).exists()}


@pytest.mark.data
@pytest.mark.parametrize("rel", SHARED_MESHES)
def test_every_shared_mesh_imports_well(shared_imports, rel):
    if rel not in shared_imports:
        pytest.skip(f"{rel} not in the shared data")
    res = shared_imports[rel]
    spec = res.spec
    assert 1 <= len(spec.boxes) <= MAX_BOXES
    assert abs(res.support_height_proxy - res.support_height_mesh) <= 0.02
    assert res.iou >= 0.6
    lo, hi = spec.bounds
    assert lo[2] >= -1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=0.03)
    low, high = EXPECTED_SUPPORT.get(spec.name, (0.37, 0.55))  # 3D-FUTURE chairs: seat tops 0.39-0.52
    assert low <= res.support_height_mesh <= high, (spec.name, res.support_height_mesh)
    expected_cat = {"sofa": "sofa", "bed": "bed", "table": "table", "table_tall": "table", "9706_stool_wood": "stool"}
    assert spec.category == expected_cat.get(spec.name, "chair")
    if spec.category in ("chair", "stool", "sofa"):
        tallest = max(spec.boxes, key=lambda b: b.center[2] + b.half_size[2])
        assert tallest.center[1] <= 0.05, "backrest must be at -y (front faces +y)"


@pytest.mark.data
def test_shared_urdf_matches_its_obj(shared_data, shared_imports):
    rel = SHARED_MESHES[0]
    via_urdf = import_mesh(shared_data / "objects" / rel.replace("geom/mesh.obj", "asset.urdf"))
    assert via_urdf.spec.name == shared_imports[rel].spec.name
    assert via_urdf.support_height_mesh == pytest.approx(shared_imports[rel].support_height_mesh, abs=1e-6)
    assert math.isclose(via_urdf.iou, shared_imports[rel].iou, abs_tol=1e-9)
