"""Smoke dual optimisation on CPU through the CLI: every output file, resumability, user errors."""

import csv
import json

import pytest

from inferact.cli import main
from inferact.scene.layout_io import load_layout
from readers import read_events
from run_outputs import LAYOUT_SMOKE_ARGS, TIMING_KEYS, OutputWatcher, csv_rows, no_temporaries, records, timeless

OUTPUTS = ("generator.json", "layout.json", "pseudo_labels.csv", "metrics.jsonl", "learning_curve.csv", "summary.json",
           "config.json", "meta.json")
ARGS = list(LAYOUT_SMOKE_ARGS)


@pytest.fixture(scope="module")
def run_dir(layout_smoke_run):
    return layout_smoke_run


def test_smoke_run_writes_every_output(run_dir):
    for name in OUTPUTS:
        assert (run_dir / name).is_file(), name
    assert [p.name for p in (run_dir / "checkpoints").iterdir()] and not (run_dir / "layout_checkpoints").exists()
    assert json.loads((run_dir / "config.json").read_text())["kind"] == "layout"  # recorded, not guessed from keys
    assert all((p / "layout.npz").is_file() for p in (run_dir / "checkpoints").iterdir())  # the generator's state inside
    dist = json.loads((run_dir / "generator.json").read_text())
    slot = dist["motions"][0]["slots"][0]
    probs = [o["probability"] for o in slot["objects"]]
    assert len(probs) == 32 and sum(probs) == pytest.approx(1.0, abs=1e-4)
    assert all(s > 0 for s in slot["placement_std"])
    layout = load_layout(run_dir / "layout.json")
    assert layout.slots[0].object == slot["objects"][0]["object"]
    with (run_dir / "pseudo_labels.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 318 and {"v_contact", "v_free", "label", "kinematic_label"} <= set(rows[0])
    assert all(r["label"] == str(int(float(r["v_contact"]) - float(r["v_free"]) > 0)) for r in rows)
    kinds = [json.loads(line)["kind"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert "window" in kinds and "frame_value" in kinds and "train" in kinds
    curve = (run_dir / "learning_curve.csv").read_text().splitlines()
    assert curve[0].startswith("iteration,env_steps") and len(curve) >= 2
    # TensorBoard: the same window scalars beside the CSV, plus PPO's losses and the frame value updates.
    events = read_events(run_dir / "tensorboard" / "events.out.tfevents.inferact")
    rows = list(csv.DictReader(curve))
    name = rows[0]["motion"]
    for metric in ("window_tracking_score", "generator_return", "top_object_prob", "top_placement_x", "top_placement_yaw"):
        assert f"window/{metric}/{name}" in events, metric
    assert [s for s, _ in events[f"window/window_tracking_score/{name}"]] == [int(r["env_steps"]) for r in rows]
    assert [round(v, 5) for _, v in events[f"window/window_tracking_score/{name}"]] == pytest.approx(
        [float(r["window_tracking_score"]) for r in rows], abs=1e-5)
    # one name, one quantity: windows carry the exploring score, evaluations the deterministic one
    records = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert all("tracking_score" not in r for r in records if r.get("kind") == "window")
    assert all("window_tracking_score" not in r for r in records if r.get("kind") == "eval")
    assert "train/loss/policy" in events and "train/samples_per_s" in events
    assert any(tag.startswith("frame_value/") for tag in events)
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in ("motion", "variant", "seed", "top_object", "top_object_prob", "support_height", "placement", "gt_placement",
                "gt_support_height", "success", "tracking_score", "train_minutes", "device", "commit"):
        assert key in summary, key
    assert summary["finished"] and summary["variant"] == "full" and 0.0 <= summary["success"] <= 1.0
    assert summary["gt_support_height"] == pytest.approx(0.45)
    # the placement error is the one definition every method uses (inferact.eval.placement): the placed object's
    # support centre (origin + yawed support_center) to the ground-truth box centre, not origin to origin
    from inferact.eval.placement import support_centre_error
    from inferact.motion.motion import GroundTruthObject
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.types import Placement

    spec = {o.name: o for o in builtin_objects()}[summary["layout"][0]["object"]]
    gt = summary["gt_layout"][0]
    expected = support_centre_error(spec, Placement(*summary["placement"]),
                                    GroundTruthObject(gt["category"], gt["support_height"], gt["x"], gt["y"], gt["yaw"]))
    assert summary["placement_error_m"] == pytest.approx(expected) and summary["placement_errors_m"] == [pytest.approx(expected)]
    # the curve points: the deterministic evaluation at fixed intervals (smoke: 2 points over 6 iterations),
    # the last one the same program and layout as the final summary
    evals = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines() if '"kind": "eval"' in line]
    assert [e["iteration"] for e in evals] == [3, 6]
    assert evals[-1]["tracking_score"]["sit_h0.45_s0"] == pytest.approx(summary["tracking_score"], abs=1e-6)
    assert "mean_to_gt_m" in summary["initial_placement"] and summary["num_objects"] == 1


def test_rerun_of_a_finished_run_does_nothing(run_dir, capsys):
    assert main(ARGS + ["--out", str(run_dir)]) == 0
    assert "already finished" in capsys.readouterr().out


def test_user_errors_are_one_line(tmp_path, capsys):
    assert main(ARGS + ["--out", str(tmp_path / "a"), "--set", "prior.alfa=1"]) == 2
    assert "unknown config key 'prior.alfa'" in capsys.readouterr().err
    assert main(["layout", "eval", str(tmp_path / "missing")]) == 2
    assert "not a layout run folder" in capsys.readouterr().err
    assert main(ARGS + ["--out", str(tmp_path / "b"), "--set", "env.num_slots=0"]) == 2
    assert "num_slots" in capsys.readouterr().err


@pytest.mark.slow
def test_interrupted_run_resumes_to_the_same_metrics(run_dir, tmp_path):
    """SIGINT at a random point after the first checkpoint, then the same command: every output equals the
    uninterrupted run's, record for record (timings aside), and no file under its final name is ever incomplete.

    The checkpoint at iteration 3 holds a window that has just started (its layouts in the envs, its episodes
    under way), so a resume that resampled the window or reset the envs would change every later record.
    """
    import random
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "inferact", *ARGS, "--out", str(out)]
    # a random point in the run's progress, not in wall time (machines differ): after 0-3 more records
    # (iterations 4-5 of 6) and up to 0.1 s more
    rng = random.Random(20240711)
    more, delay = rng.randrange(4), rng.uniform(0.0, 0.1)

    def lines() -> int:
        return (out / "metrics.jsonl").read_text().count("\n")

    with OutputWatcher(out) as watcher:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        while not (out / "checkpoints" / "ckpt_0000000003").is_dir():
            assert proc.poll() is None, proc.stderr.read()[-3000:]
            time.sleep(0.02)
        target = lines() + more
        while lines() < target and proc.poll() is None:
            time.sleep(0.01)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=600) == 130, "the run finished before the interrupt landed"
        assert json.loads((out / "meta.json").read_text())["status"] == "stopped" and not (out / "summary.json").exists()
        assert [p.name for p in (out / "checkpoints").iterdir()] == ["ckpt_0000000003"], "interrupted after the last checkpoint"
        no_temporaries(out)
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=3000)
        assert done.returncode == 0, done.stderr[-3000:]
    assert not watcher.problems, watcher.problems
    assert [s["status"] for s in json.loads((out / "meta.json").read_text())["segments"]] == ["interrupted", "finished"]
    no_temporaries(out)
    assert records(out / "metrics.jsonl") == records(run_dir / "metrics.jsonl")
    assert csv_rows(out / "learning_curve.csv") == csv_rows(run_dir / "learning_curve.csv")
    for name in ("summary.json", "generator.json", "layout.json"):
        assert timeless(json.loads((out / name).read_text())) == timeless(json.loads((run_dir / name).read_text())), name
    assert (out / "pseudo_labels.csv").read_bytes() == (run_dir / "pseudo_labels.csv").read_bytes()

    def scalars(folder):
        events = read_events(folder / "tensorboard" / "events.out.tfevents.inferact")
        return {tag: values for tag, values in events.items() if tag.split("/")[-1] not in TIMING_KEYS}

    assert scalars(out) == scalars(run_dir)


def test_checkpoint_without_the_generator_state_is_refused(run_dir, tmp_path, capsys):
    """A run interrupted before checkpoints held the layout state (it was in layout_checkpoints/) cannot continue
    identically: one-line error naming --force, before anything is written or compiled."""
    import shutil

    out = tmp_path / "old"
    shutil.copytree(run_dir, out)
    (out / "summary.json").unlink()  # an unfinished run: no summary, its status stopped
    meta = json.loads((out / "meta.json").read_text())
    meta["status"] = "stopped"
    (out / "meta.json").write_text(json.dumps(meta))
    for folder in (out / "checkpoints").iterdir():  # what the checkpoints of that version held
        (folder / "layout.npz").unlink()
        manifest = json.loads((folder / "manifest.json").read_text())
        del manifest["extras"]
        (folder / "manifest.json").write_text(json.dumps(manifest))
    meta = (out / "meta.json").read_text()
    assert main(ARGS + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds no layout generator state" in err and "--force" in err and err.count("\n") == 1, err
    assert (out / "meta.json").read_text() == meta


@pytest.mark.slow
def test_a_run_without_env_state_resumes_its_window_on_reset_envs(tmp_path, monkeypatch):
    """``ppo.checkpoint_env_state=false`` (the paper preset: a GPU's envs are too large to carry between machines):
    a run stopped just after its iteration-3 checkpoint, whose window was then under way, resumes with everything
    but the envs (the generator, its optimiser and baselines as saved), leaves its first iteration's rollout out,
    puts that window's layouts back into the reset envs, closes the window after its hold_steps of kept steps, and
    finishes with every record once."""
    import shutil

    import jax
    import numpy as np

    from inferact.layout import dual
    from inferact.rl import checkpoint as ckpt

    out = tmp_path / "run"
    args = ARGS + ["ppo.checkpoint_env_state=false", "--out", str(out)]
    save = ckpt.save_checkpoint

    def save_then_stop(directory, train_state, *a, **k):  # Ctrl-C right after the first checkpoint is on disk
        path = save(directory, train_state, *a, **k)
        if path.name == "ckpt_0000000003":
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(ckpt, "save_checkpoint", save_then_stop)
    assert main(args) == 130
    monkeypatch.setattr(ckpt, "save_checkpoint", save)
    saved = tmp_path / "ckpt_0000000003"
    shutil.copytree(out / "checkpoints" / "ckpt_0000000003", saved)
    assert not ckpt.env_state_saved(saved)
    assert not [e for e in json.loads((saved / "manifest.json").read_text())["leaves"] if e["key"].startswith(".env_state")]

    restored, starts = [], []  # the LayoutState each restore_window / start_window of the resumed run is given
    init = dual.DualLoop.__init__

    def spying_init(self, *a, **k):
        init(self, *a, **k)
        restore, start = self.restore_window, self.start_window

        def spy_restore(S):
            restored.append(jax.device_get(S))
            S, fresh = restore(S)
            restored.append(jax.device_get(fresh))
            return S, fresh

        def spy_start(S):
            starts.append(jax.device_get(S))
            return start(S)

        self.restore_window, self.start_window = spy_restore, spy_start

    monkeypatch.setattr(dual.DualLoop, "__init__", spying_init)
    assert main(args) == 0
    segments = json.loads((out / "meta.json").read_text())["segments"]
    assert [s["status"] for s in segments] == ["interrupted", "finished"]
    assert all(s["device"].startswith("cpu:") for s in segments)  # each call names what it computed on
    assert json.loads((out / "summary.json").read_text())["finished"]
    assert len(restored) == 2, "the resumed run restores its window once, at its first iteration"
    given, fresh = restored
    stored = ckpt.load_checkpoint(saved, given, extra=dual.CHECKPOINT_EXTRA)
    assert int(stored.started) == 1 and int(stored.window_steps) == 0  # saved mid-window: the window had just begun
    for field in ("gen_params", "gen_opt", "baseline", "baseline_set", "rng", "window_ids", "window_u", "window_bin"):
        a, b = jax.tree_util.tree_leaves(getattr(stored, field)), jax.tree_util.tree_leaves(getattr(given, field))
        assert all(np.array_equal(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x,
                                  jax.random.key_data(y) if jax.dtypes.issubdtype(y.dtype, jax.dtypes.prng_key) else y)
                   for x, y in zip(a, b)), field
    assert int(given.window_steps) == 0, "the first resumed iteration's rollout (envs without the layouts) is left out"
    assert np.array_equal(np.asarray(fresh.info["layout_ids"]), np.asarray(stored.window_ids))  # the window's objects
    rows = records(out / "metrics.jsonl")
    train = [int(r["iteration"]) for r in rows if r["kind"] == "train"]
    assert train == [1, 2, 3, 4, 5, 6]  # none doubled, none lost
    # windows: 8 control steps = 2 iterations of 4; the first segment's at 3, then the same window, restored at 4,
    # closes at 6 after iterations 5 and 6
    assert [r["iteration"] for r in rows if r["kind"] == "window"] == [3, 6]
    assert [r["iteration"] for r in rows if r["kind"] == "eval"] == [3, 6]
    assert len(starts) == 1  # only after the restored window's end (iteration 6)
