"""The bad-input corpus: every case exits 2 with exactly one ``error:`` line, no traceback, and writes nothing.

Each case runs the real command line (in-process, from a scratch folder holding the fixtures)
and the folder is compared before and after: a refused command must not leave a file behind.
Nothing here compiles (every case is refused before any work starts).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from inferact.cli import main

UNWRITABLE = "/proc/inferact_unwritable"  # creating anything under /proc fails, even as root


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """A scratch folder with good and bad inputs the cases point at."""
    from inferact.motion.motion import save_npz
    from inferact.motion.procedural import synthesize

    d = tmp_path_factory.mktemp("corpus")
    save_npz(synthesize("sit", 0.45, seed=0), d / "good.npz")
    (d / "afile").write_text("not a folder\n")
    (d / "corrupt.npz").write_bytes(b"PK\x03\x04 truncated")
    (d / "existing.npz").write_bytes((d / "good.npz").read_bytes())
    (d / "existing.json").write_text("{}\n")
    (d / "binary.json").write_bytes(b"\xff\xfe\x00garbage\x80")
    (d / "no_x.json").write_text(json.dumps({"slots": [{"object": "chair_dining", "y": 1.0, "yaw": 0.0}]}))
    (d / "only_corrupt").mkdir()
    (d / "only_corrupt" / "clip.npz").write_bytes(b"PK\x03\x04 truncated")
    (d / "preview_done").mkdir()
    (d / "preview_done" / "video.mp4").write_bytes(b"old video")
    (d / "summon_done").mkdir()
    (d / "summon_done" / "summon.json").write_text("{}\n")
    rec = {"motion": "sit_h0.45_s0", "method": "summon", "object": "chair_dining", "placement_error": 0.01}
    (d / "suite").mkdir()
    (d / "suite" / "summary.json").write_text(json.dumps([rec]))
    (d / "report_done").mkdir()
    (d / "report_done" / "summary.json").write_text(json.dumps([rec]))
    (d / "not_objects.json").write_text(json.dumps([1, 2]))
    (d / "no_motion.json").write_text(json.dumps([{"method": "summon"}]))
    (d / "interrupted").mkdir()
    (d / "interrupted" / "summary.json").write_text(json.dumps([rec]))
    (d / "interrupted" / "meta.json").write_text(json.dumps({"status": "interrupted", "segments": []}))
    (d / "nosummary").mkdir()
    import trimesh

    trimesh.creation.box((0.5, 0.5, 0.45)).export(d / "box.obj")
    (d / "objects_bad").mkdir()
    (d / "objects_bad" / "chair.json").write_bytes(b"\xff\xfe\x00\x80")
    run = d / "track_damaged"  # a tracker run folder whose checkpoint's state.npz was cut short
    (run / "checkpoints" / "ckpt_0000000001").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(_track_config()))
    np.savez(run / "checkpoints" / "ckpt_0000000001" / "state.npz", leaf_00000=np.arange(1000.0))
    data = (run / "checkpoints" / "ckpt_0000000001" / "state.npz").read_bytes()
    (run / "checkpoints" / "ckpt_0000000001" / "state.npz").write_bytes(data[: len(data) // 2])
    (run / "checkpoints" / "ckpt_0000000001" / "manifest.json").write_text(json.dumps(
        {"format": 1, "step": 1, "env_state_saved": True, "leaves": [{"key": "x", "name": "leaf_00000"}]}))
    return d


def _track_config() -> dict:
    from inferact.track.tracker import TrackConfig, config_to_dict, resolve_config

    return config_to_dict(resolve_config(TrackConfig()))


# (argv, a fragment the error line must contain); paths are relative to the corpus folder
CASES = [
    # bench: arguments and the output checked before anything compiles
    (["bench", "--envs", "abc"], "--envs"),
    (["bench", "--steps", "0"], "--steps"),
    (["bench", "--layout-iterations", "-1"], "--layout-iterations"),
    (["bench", "--layout-iterations", "30"], "--layout-iterations must be 0 (skip) or >= 48"),
    (["bench", "--out", "results"], "--out"),
    # motion
    (["motion", "info", "missing.npz"], "does not exist"),
    (["motion", "info", "good.npz", "--fps", "1e9"], "outside the supported range"),
    (["motion", "info", "good.npz", "--fps", "nan"], "outside the supported range"),
    (["motion", "info", "proc:sit:9"], "outside"),
    (["motion", "info", "proc:sit:x"], "height must be a number"),
    (["motion", "info", "corrupt.npz"], ""),
    (["motion", "info"], "required: FILE"),
    (["motion", "export", "good.npz", "--out", "preview_done"], "must end in .npz"),
    (["motion", "export", "good.npz", "--out", "x.npy"], "must end in .npz"),
    (["motion", "export", "good.npz", "--out", "noextension"], "must end in .npz"),
    (["motion", "export", "good.npz", "--out", "existing.npz"], "--force"),
    (["motion", "export", "good.npz", "--out", "afile/x.npz"], "is a file"),
    (["motion", "export", "good.npz", "--out", UNWRITABLE + "/x.npz"], "cannot write"),
    (["motion", "export", "good.npz", "--out", "y.npz", "--fps", "abc"], "fps must be a number"),
    (["motion", "export", "good.npz", "--out", "y.npz", "--fps", "1e9"], "outside the supported range"),
    (["motion", "synth", "sit", "--height", "0.45", "--out", "afile/x.npz"], "is a file"),
    (["motion", "synth", "sit", "--height", "0.45", "--fps", "1e9", "--out", "s.npz"], "outside the supported range"),
    (["motion", "synth", "sit", "--height", "0.45", "--out", "existing.npz"], "--force"),
    # objects
    (["objects", "import", "box.obj", "--out", "afile/x.json"], "is a file"),
    (["objects", "import", "box.obj", "--out", "existing.json"], "--force"),
    (["objects", "import", "box.obj", "--out", "x.txt"], "must end in .json"),
    (["objects", "import", "box.obj", "--up", "x"], "invalid choice"),
    (["objects", "list", "--source", "objects_bad"], "not UTF-8"),
    # preview / demo
    (["preview", "--motion", "good.npz", "--out", "afile"], "is a file"),
    (["preview", "--motion", "good.npz", "--out", "preview_done"], "--force"),
    (["preview", "--motion", "good.npz", "--out", UNWRITABLE], "cannot write"),
    (["preview", "--motion", "missing.npz", "--out", "p"], "does not exist"),
    (["preview", "--motion", "good.npz", "--fps", "1e9", "--out", "p"], "outside the supported range"),
    (["preview", "--motion", "proc:sit:0.45", "--layout", "binary.json", "--out", "p"], "not UTF-8"),
    (["preview", "--motion", "proc:sit:0.45", "--layout", "no_x.json", "--out", "p"], 'missing key "x"'),
    (["preview", "--motion", "good.npz", "--layout", "no_x.json", "--objects", "nofolder", "--out", "p"], ""),
    (["demo", "--out", "afile"], "is a file"),
    (["demo", "--out", "p", "--width", "1048576"], "larger than"),
    (["demo", "--out", UNWRITABLE], "cannot write"),
    (["demo", "--out", "preview_done"], "--force"),
    # track / layout
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "afile"], "is a file"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", UNWRITABLE], "cannot write"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--resume"], "drop --resume"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--set", "ppo.num_envz=4"], "num_envs"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--set", "ppo.learning_rate_end=-1"],
     "learning_rate_end"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--minutes", "0"], "--minutes"),
    (["track", "eval", "track_damaged"], "cannot read checkpoint"),
    (["track", "eval", "nosummary"], "not a tracker run folder"),
    (["layout", "train", "--motion", "proc:sit:0.45", "--out", "afile"], "is a file"),
    (["layout", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--resume"], "drop --resume"),
    # SUMMON
    (["baseline", "summon", "--motion", "good.npz", "--out", "afile"], "is a file"),
    (["baseline", "summon", "--motion", "good.npz", "--out", UNWRITABLE], "cannot write"),
    (["baseline", "summon", "--motion", "proc:sit:0.45", "--out", "summon_done"], "--force"),
    (["baseline", "summon", "--motion", "good.npz", "--fps", "1e9", "--out", "s"], "outside the supported range"),
    (["baseline", "summon", "--motion", "missing.npz", "--out", "s"], "does not exist"),
    (["baseline", "summon-suite", "--out", "afile"], "is a file"),
    (["baseline", "summon-suite", "--fps", "1e9", "--out", "s"], "outside the supported range"),
    (["baseline", "summon-suite", "--motions", "only_corrupt", "--out", "s"], "no clip could be used"),
    (["baseline", "summon-suite", "--out", "report_done"], "unknown origin"),
    (["baseline", "summon-report", "binary.json", "--out", "r"], "not UTF-8"),
    (["baseline", "summon-report", "not_objects.json", "--out", "r"], "not an object"),
    (["baseline", "summon-report", "no_motion.json", "--out", "r"], "no 'motion'"),
    (["baseline", "summon-report", "suite", "suite/summary.json", "--out", "r"], "given twice"),
    (["baseline", "summon-report", "suite", "report_done", "--out", "r"], "appears in both"),
    (["baseline", "summon-report", "suite", "--out", "suite"], "one of the inputs"),
    (["baseline", "summon-report", "suite", "--tolerance", "nan", "--out", "r"], "--tolerance"),
    (["baseline", "summon-report", "suite", "--tolerance", "-1", "--out", "r"], "--tolerance"),
    (["baseline", "summon-report", "interrupted", "--out", "r"], "incomplete"),
    (["baseline", "summon-report", "suite", "--out", "report_done"], "--force"),
    (["baseline", "summon-report", "suite", "--out", "afile"], "is a file"),
    (["baseline", "summon-physics", "--motion", "proc:sit:0.45", "--out", "phys", "--set", "ppo.bogus=1"], "bogus"),
    (["baseline", "summon-physics", "--motion", "proc:sit:0.45", "--out", "afile"], "is a file"),
    (["baseline", "summon-physics", "--motion", "missing.npz", "--out", "phys"], "does not exist"),
    # suite
    (["suite", "table1", "--root", "afile"], "is a file"),
    (["suite", "table1", "--results", UNWRITABLE], "cannot write"),
    (["suite", "table1", "--address", "10.0.0.1:6379"], "--executor ray"),
    (["suite", "table1", "--executor", "ray", "--cpus-per-cell", "0"], "--cpus-per-cell"),
    (["suite", "table1", "--executor", "ray", "--retries", "-1"], "--retries"),
    (["suite", "table1", "--executor", "ray", "--address", " "], "--address is empty"),
    (["suite", "table1", "--executor", "dask"], "invalid choice"),
    (["suite", "media", "nosummary"], "no summary.json"),
    (["suite", "media", "suite", "--width", "17"], "16"),
    # issue 28: values accepted before, messages that pointed the wrong way
    (["preview", "--motion", "proc:sit:0.45", "--objects", "objects_bad", "--out", "p"], "pass --layout too"),
    (["suite", "table1", "--retries", "-1"], "--retries"),
    (["suite", "table1", "--methods", ""], "names no method"),
    (["suite", "table1", "--seeds", "-1"], "--seeds: -1 is below 0"),
    (["suite", "table1", "--seeds", "x"], "--seeds: 'x' is not an integer"),
    (["suite", "table1", "--seeds", ""], "--seeds is empty"),
    (["suite", "table1", "--seeds", "1,1"], "seed 1 is given twice"),
    (["suite", "table1", "--minutes", "inf"], "finite"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--minutes", "inf"], "--minutes"),
    (["layout", "train", "--motion", "proc:sit:0.45", "--out", "fresh", "--minutes", "inf"], "--minutes"),
    (["objects", "import", "box.obj", "--name", "../../etc/x"], "--name '../../etc/x' is not an object name"),
    (["objects", "import", "box.obj", "--max-boxes", "0"], "--max-boxes must be between 1 and"),
    (["motion", "info", "only_corrupt"], "is a folder"),
    (["track", "train", "--motion", "only_corrupt", "--out", "fresh"], "is a folder"),
    (["track", "publish", "--out", "afile", "nosummary"], "--out afile is a file"),
    (["motion", "export", "good.npz", "--out", "x.npz/"], "ends in '/'"),
    (["track", "train", "--motion", "proc:sit:0.45", "--out", UNWRITABLE], f"--out {UNWRITABLE}: cannot write in /proc"),
    # argparse
    (["nosuchcommand"], "invalid choice"),
    (["track", "train"], "required"),
]


def _tree(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size if p.is_file() else -1 for p in sorted(folder.rglob("*"))}


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse
        return int(exc.code)


@pytest.mark.parametrize("argv, fragment", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_error_line_and_leaves_nothing(corpus, monkeypatch, capsys, argv, fragment):
    monkeypatch.chdir(corpus)
    before = _tree(corpus)
    code = _run(argv)
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("warning: ")]
    assert code == 2, (code, out[-500:], err[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err + out
    assert fragment in lines[0], lines[0]
    assert _tree(corpus) == before, "a refused command left or changed files"


def test_subprocess_errors_are_one_line_and_stdout_is_clean(corpus):
    """As a user sees it: one stderr line, nothing on stdout (no 'Failed to import warp'), exit 2."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    for argv in (["track", "train", "--motion", "proc:sit:0.45", "--out", "afile"], ["motion", "info"]):
        done = subprocess.run([sys.executable, "-m", "inferact", *argv], cwd=corpus, capture_output=True, text=True,
                              timeout=300, env=env)
        assert done.returncode == 2, done.stderr
        assert done.stdout == "", done.stdout
        assert done.stderr.count("\n") == 1 and done.stderr.startswith("error: "), done.stderr
