"""The ``inferact motion`` CLI: info / export / synth, and one-line errors (exit 2) for bad input."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from inferact import cli
from inferact.character import skeleton as sk
from inferact.errors import InferactError
from inferact.motion.load import load_motion

from ase_files import write_skeleton_motion
from test_motion_load import smooth_qpos


@pytest.fixture
def run(monkeypatch, capsys):
    """Run ``inferact ARGS`` through the real entry point; returns (rc, stdout, stderr)."""
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("inferact.motion.cli",))

    def _run(*argv):
        rc = cli.main([str(a) for a in argv])
        out = capsys.readouterr()
        return rc, out.out, out.err

    return _run


@pytest.fixture
def clip(tmp_path):
    """A 3 s synthetic SkeletonMotion at 60 fps."""
    path = tmp_path / "clip.npy"
    write_skeleton_motion(path, smooth_qpos(181, 60.0), fps=60)
    return path


def test_info_text_and_json(run, clip):
    rc, out, _ = run("motion", "info", clip)
    assert rc == 0 and "ground offset applied" in out and "window none" in out and "91 at 30 fps" in out
    rc, out, _ = run("motion", "info", clip, "--json")
    info = json.loads(out)
    assert rc == 0 and info["frames"] == 91 and info["fps"] == 30.0 and info["source_fps"] == 60.0
    assert info["windows"] == [{"start_s": 0.0, "end_s": 3.0, "kind": "none"}]
    assert info["root_height_min"] <= info["root_height_max"] and info["ground_offset_m"] != 0.0


def test_export_writes_the_contract_keys(run, clip, tmp_path):
    out_path = tmp_path / "out" / "clip.npz"
    rc, out, _ = run("motion", "export", clip, "--out", out_path, "--fps", 20, "--start", 0.5, "--end", 2.5)
    assert rc == 0 and out_path.is_file() and "wrote" in out
    with np.load(out_path) as data:
        assert {"fps", "qpos", "qvel", "body_names", "body_pos", "contact"} <= set(data.files)
        T = len(data["qpos"])
        assert T == 41 and float(data["fps"]) == 20.0
        assert data["qpos"].shape == (T, 35) and data["qvel"].shape == (T, 34)
        assert data["body_pos"].shape == (T, 15, 3) and data["contact"].shape == (T,) and data["contact"].dtype == bool
        assert tuple(data["body_names"]) == sk.BODY_NAMES
    again = load_motion(out_path, fps=20.0)
    assert again.num_frames == 41


def test_synth_writes_layout(run, tmp_path):
    pytest.importorskip("inferact.motion.procedural")
    out_path = tmp_path / "sit.npz"
    rc, out, err = run("motion", "synth", "sit", "--height", 0.45, "--seed", 1, "--out", out_path)
    assert rc == 0, err
    assert "ground-truth layout" in out and "0.450" in out
    with np.load(out_path) as data:
        assert "layout" in data.files and np.isclose(data["layout"][0, 0], 0.45)


def _bad_files(tmp_path, clip):
    bad = {}
    bad["missing"] = tmp_path / "does_not_exist.npy"
    truncated = tmp_path / "truncated.npy"
    truncated.write_bytes(clip.read_bytes()[:300])
    bad["truncated"] = truncated
    text = tmp_path / "text.npy"
    text.write_text("not a numpy file\n")
    bad["non-npy"] = text
    plain = tmp_path / "plain.npy"
    np.save(plain, np.zeros((10, 3)))
    bad["plain array"] = plain
    other = tmp_path / "other_pickle.npy"
    np.save(other, {"hello": np.zeros(3)}, allow_pickle=True)
    bad["not a SkeletonMotion"] = other
    data = np.load(clip, allow_pickle=True).item()
    data["skeleton_tree"]["node_names"] = list(reversed(data["skeleton_tree"]["node_names"]))
    renamed = tmp_path / "renamed.npy"
    np.save(renamed, data, allow_pickle=True)
    bad["different skeleton (names)"] = renamed
    data = np.load(clip, allow_pickle=True).item()
    data["skeleton_tree"]["local_translation"]["arr"][10, 2] -= 0.05  # a 5 cm longer thigh
    longer = tmp_path / "longer.npy"
    np.save(longer, data, allow_pickle=True)
    bad["different skeleton (offsets)"] = longer
    data = np.load(clip, allow_pickle=True).item()
    data["rotation"]["arr"][5, 3, 0] = np.nan
    nan = tmp_path / "nan.npy"
    np.save(nan, data, allow_pickle=True)
    bad["NaN"] = nan
    data = np.load(clip, allow_pickle=True).item()
    data["fps"] = 0
    zero = tmp_path / "zero_fps.npy"
    np.save(zero, data, allow_pickle=True)
    bad["file fps 0"] = zero
    short = tmp_path / "short.npy"
    write_skeleton_motion(short, smooth_qpos(40, 60.0), fps=60)
    bad["shorter than 1 s"] = short
    npz = tmp_path / "bad.npz"
    np.savez(npz, fps=30.0, qpos=np.zeros((5, 35)))
    bad["npz without keys"] = npz
    return bad


def test_bad_inputs_are_one_line_errors(run, tmp_path, clip):
    for label, path in _bad_files(tmp_path, clip).items():
        rc, out, err = run("motion", "info", path)
        assert rc == 2, (label, rc, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (label, err)
        assert "Traceback" not in err
        if "skeleton" in label:
            assert "different skeleton" in err, (label, err)


@pytest.mark.parametrize(
    "extra, needle",
    [
        (("--fps", 0), "outside the supported range"),
        (("--fps", -5), "outside the supported range"),
        (("--start", 5.0), "outside the clip"),
        (("--end", 9.0), "outside the clip"),
        (("--start", -1.0), "outside the clip"),
        (("--start", 2.0, "--end", 1.0), "must be after"),
        (("--start", 1.0, "--end", 1.5), "at least 1 s"),
        (("--start", 0.5, "--crop", "auto"), "not both"),
    ],
)
def test_bad_export_options(run, clip, tmp_path, extra, needle):
    rc, _, err = run("motion", "export", clip, "--out", tmp_path / "x.npz", *extra)
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.npz").exists()


def test_unpickling_garbage_is_an_inferact_error(tmp_path):
    path = tmp_path / "garbage.npy"
    header = b"\x93NUMPY\x01\x00v\x00{'descr': '|O', 'fortran_order': False, 'shape': (), }" + b" " * 52 + b"\n"
    path.write_bytes(header + pickle.dumps(object())[:5])
    with pytest.raises(InferactError):
        load_motion(path)


def test_help_texts(run, capsys):
    expected = {
        ("motion", "--help"): "info",
        ("motion", "info", "--help"): "ground offset",
        ("motion", "export", "--help"): "--crop",
        ("motion", "synth", "--help"): "--height",
    }
    for argv, needle in expected.items():
        with pytest.raises(SystemExit) as exc:
            run(*argv)
        assert exc.value.code == 0
        assert needle in capsys.readouterr().out, argv
