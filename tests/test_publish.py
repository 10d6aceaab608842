"""Published results (inferact.harness.publish): slim checkpoints, portable identities, publish / restore of suite
cells, and the suite reusing what is published. Fake run folders built by hand; no training."""

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from inferact.errors import InferactError
from inferact.rl import checkpoint as ckpt
from inferact.rl.config import smoke_config
from inferact.rl.networks import make_ppo_networks
from inferact.rl.ppo import init_train_state, train
from inferact.runs.legacy_keys import LEGACY_DEFAULT_KEYS
from toy_env import PointMassEnv

ENV = PointMassEnv(mode="moving", num_slots=1, episode_length=20)
CFG = smoke_config(num_envs=8, unroll_length=8, num_minibatches=2, update_epochs=1, num_timesteps=8 * 8 * 2,
                   checkpoint_interval=1, keep_checkpoints=3, log_interval=1,
                   network=ENV.network_config(hidden_sizes=(16,), embed_dim=4, action_std=0.3))


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(jax.device_get(tree))]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Two toy PPO iterations with their checkpoints (a few seconds of CPU)."""
    folder = tmp_path_factory.mktemp("toy") / "checkpoints"
    result = train(ENV, CFG, checkpoint_dir=folder)
    return folder, result


def _template():
    nets = make_ppo_networks(CFG.network, ENV.observation_size, ENV.action_size)
    return nets, init_train_state(ENV, nets, CFG)


def test_slim_checkpoint_round_trip_and_refused_for_training(trained, tmp_path):
    folder, result = trained
    latest = ckpt.latest_checkpoint(folder)
    extra = {"window": np.arange(4, dtype=np.float32)}
    full = ckpt.save_checkpoint(tmp_path / "full", result.train_state, CFG, extras={"layout": extra})
    slim = ckpt.write_slim_checkpoint(full, tmp_path / "slim" / full.name)
    assert ckpt.is_slim(slim) and not ckpt.is_slim(latest) and ckpt.verify_checkpoint(slim) == slim
    meta = json.loads((slim / "manifest.json").read_text())
    assert not any(e["key"].startswith((".value_params", ".opt_state", ".env_state")) for e in meta["leaves"])
    assert (slim / "state.npz").stat().st_size < (full / "state.npz").stat().st_size / 2
    nets, template = _template()
    loaded = ckpt.load_checkpoint(slim, template)
    saved = result.train_state
    for name in ("policy_params", "normalizer"):  # what evaluation reads: exactly as trained
        for x, y in zip(_leaves(getattr(loaded, name)), _leaves(getattr(saved, name))):
            assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert int(loaded.step) == int(saved.step)
    for name in ("value_params", "opt_state", "env_state"):  # the dropped leaves: the template's
        for x, y in zip(_leaves(getattr(loaded, name)), _leaves(getattr(template, name))):
            assert np.array_equal(x, y), name
    assert np.array_equal(np.asarray(ckpt.load_checkpoint(slim, extra, extra="layout")["window"]), extra["window"])
    params = ckpt.load_model_params(slim, nets)  # the track-eval path (no env) loads it too
    assert all(np.array_equal(x, y) for x, y in zip(_leaves(params.policy), _leaves(saved.policy_params)))
    # training cannot continue from it, neither through PPO nor through a resuming run's first step
    message = "is a published evaluation-only checkpoint; training cannot continue from it"
    with pytest.raises(InferactError, match=message):
        ckpt.load_checkpoint(slim, template, training=True)
    with pytest.raises(InferactError, match=message):
        train(ENV, CFG.replace(num_timesteps=8 * 8 * 3), checkpoint_dir=tmp_path / "slim", resume=True)
    from inferact.track.tracker import truncate_metrics

    (tmp_path / "metrics.jsonl").write_text('{"kind": "train", "iteration": 9}\n')
    with pytest.raises(InferactError, match=message):
        truncate_metrics(tmp_path / "metrics.jsonl", slim, 0.0)
    assert (tmp_path / "metrics.jsonl").read_text() == '{"kind": "train", "iteration": 9}\n'  # untouched


def test_trainable_checkpoint_keeps_critic_and_optimiser_and_training_continues_from_it(trained, tmp_path):
    _, result = trained
    full = ckpt.save_checkpoint(tmp_path / "full", result.train_state, CFG, extras={"layout": {"w": np.arange(3.0)}})
    kept = ckpt.write_trainable_checkpoint(full, tmp_path / "trainable" / full.name)
    meta = json.loads((kept / "manifest.json").read_text())
    assert not ckpt.is_slim(kept) and ckpt.check_trainable(kept) == kept and not ckpt.env_state_saved(kept)
    keys = [e["key"] for e in meta["leaves"]]
    assert not any(k.startswith(".env_state") for k in keys)  # the clip's reference poses are never published
    assert any(k.startswith(".opt_state") for k in keys) and any(k.startswith(".value_params") for k in keys)
    nets, template = _template()
    loaded = ckpt.load_checkpoint(kept, template, training=True)
    for name in ("policy_params", "value_params", "opt_state", "normalizer"):
        for x, y in zip(_leaves(getattr(loaded, name)), _leaves(getattr(result.train_state, name))):
            assert np.array_equal(x, y), name
    for x, y in zip(_leaves(loaded.env_state), _leaves(template.env_state)):  # freshly reset envs
        assert np.array_equal(x, y)
    assert ckpt.checkpoint_extras(kept) == ("layout",)
    resumed = train(ENV, CFG.replace(num_timesteps=8 * 8 * 3), checkpoint_dir=tmp_path / "trainable", resume=True)
    assert int(resumed.train_state.step) == int(result.train_state.step) + 1


def test_a_normal_checkpoint_missing_leaves_is_still_an_error(trained, tmp_path):
    folder, _ = trained
    broken = tmp_path / "ckpt_0000000002"
    shutil.copytree(ckpt.latest_checkpoint(folder), broken)
    meta = json.loads((broken / "manifest.json").read_text())
    meta["leaves"] = [e for e in meta["leaves"] if not e["key"].startswith(".value_params")]
    (broken / "manifest.json").write_text(json.dumps(meta))
    with pytest.raises(InferactError, match="has no value for .value_params"):
        ckpt.load_checkpoint(broken, _template()[1])


# ---- fake suite cells ---------------------------------------------------------------------------------------------

from inferact.harness import publish  # noqa: E402
from inferact.harness.suites import EvalMotion, check_cell, expand_suite, mark_cell  # noqa: E402

LICENSED = ("run.log", "top_view.png", "trajectory.npz", "trajectory_b.npz", "recording.rrd", "video.mp4")
"""Files of a run folder that draw the motion (or log it): never published."""


def _clip(folder: Path, name: str = "armchair") -> EvalMotion:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.npy"
    path.write_bytes(b"the same clip bytes on every machine")
    return EvalMotion(name, str(path), "sit", str(path))


def _cells(root: Path, motion: EvalMotion, suite: str = "table1", preset="cpu") -> dict:
    return {c.method.name: c for c in expand_suite(suite, preset, root=root, program=("inferact",), motions=[motion])}


def _json(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def _meta(cell, commit: str = "abc1234") -> dict:
    argv = ["/machine/a/inferact/__main__.py", *cell.command[1:], "--minutes", "30"]
    return {"argv": argv, "device": "cpu:cpu (x1)", "backend": "native", "threads": 2,
            "start_time": "2026-12-22T02:42:55+00:00", "end_time": "2026-12-22T03:52:55+00:00",
            "segments": [{"command": argv, "commit": commit, "machine": {"cpu_model": "AMD EPYC", "cores": 2}},
                         {"command": argv, "commit": "def5678", "machine": {"cpu_model": "AMD EPYC", "cores": 2}}]}


def _licensed(folder: Path) -> None:
    for name in LICENSED:
        (folder / name).write_bytes(b"motion-derived bytes")
    _json(folder / "media.json", {"summary_mtime": 0})
    (folder / "tensorboard").mkdir(exist_ok=True)
    (folder / "tensorboard" / "events.out.tfevents.inferact").write_bytes(b"events")


def _checkpoints(folder: Path, train_state, extras=None) -> None:
    for step in (1, 2, 3):
        ckpt.save_checkpoint(folder, train_state.replace(step=train_state.step * 0 + step), CFG, extras=extras)


def fake_summon(cell) -> None:
    mark_cell(cell)
    d = cell.run_dir
    _json(d / "layout.json", {"slots": [{"object": "chair_kitchen", "x": 0.1, "y": 1.0, "yaw": 3.0}]})
    _json(d / "summon.json", {"motion": cell.motion.name, "method": "summon", "success": True, "non_collision": 0.99,
                              "non_collision_capsules": 0.995, "motion_file": cell.motion.file, "commit": "abc1234",
                              "clusters": [{"object": "chair_kitchen", "x": 0.1, "y": 1.0, "yaw": 3.0}]})
    (d / "run.log").write_text("SUMMON log\n")
    (d / "top_view.png").write_bytes(b"png of the motion")


def fake_physics(cell, summon_cell, train_state, finished=False) -> None:
    mark_cell(cell)
    d = cell.run_dir
    layout = {"slots": [{"object": "chair_kitchen", "x": 0.1, "y": 1.0, "yaw": 3.0}]}
    _json(d / "meta.json", _meta(cell))
    _json(d / "tracker" / "config.json", {**publish.current_config(cell), "layout": str(summon_cell.run_dir / "layout.json")})
    clips = lambda score: [{"motion": cell.motion.name, "tracking_score": score, "success_rate": score / 2, "contact_rate": 0.4}]  # noqa: E731
    (d / "tracker" / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in (
        {"kind": "train", "iteration": 1, "env_steps": 64, "train_seconds": 30.0},
        {"kind": "eval", "iteration": 2, "env_steps": 128, "train_seconds": 60.0, "clips": clips(0.3)},
        {"kind": "eval", "iteration": 3, "env_steps": 192, "train_seconds": 90.0, "clips": clips(0.5)})))
    _json(d / "tracker" / "summary.json", {"clips": [{"motion": cell.motion.name, "layout": layout}], "finished": finished})
    _checkpoints(d / "tracker" / "checkpoints", train_state)
    _json(d / "summary.json", {"motion": cell.motion.name, "method": "summon_physics", "object": "chair_kitchen",
                               "placement": [0.1, 1.0, 3.0], "non_collision": 0.98, "success": 0.25, "tracking_score": 0.5,
                               "env_steps": 192, "train_minutes": 1.5, "finished": finished, "device": "cpu:cpu (x1)",
                               "commit": "def5678", "seed": cell.seed, "layout_file": str(summon_cell.run_dir / "layout.json")})
    _licensed(d)
    _licensed(d / "tracker")


def fake_layout(cell, train_state, finished=True) -> None:
    mark_cell(cell)
    d = cell.run_dir
    m = cell.motion.name
    slots = [{"object": "armchair", "x": 0.0, "y": 0.9, "yaw": 3.1}]
    _json(d / "meta.json", _meta(cell))
    _json(d / "config.json", publish.current_config(cell))
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in (
        {"kind": "window", "iteration": 1, "env_steps": 8192, "train_seconds": 20.0},  # the cpu preset's 256 x 32 batch
        {"kind": "eval", "iteration": 2, "tracking_score": {m: 0.4}, "success": {m: 0.5}},
        {"kind": "window", "iteration": 3, "env_steps": 24576, "train_seconds": 60.0})))
    _json(d / "generator.json", {"motions": [{"motion": m, "slots": []}]})
    (d / "pseudo_labels.csv").write_text("motion,frame,v_contact,v_free,label,kinematic_label\n")
    _json(d / "layouts" / f"{m}.json", {"slots": slots})
    _json(d / "layout.json", {"slots": slots})
    rec = {"motion": m, "tracking_score": 0.6, "success": 1.0, "contact_rate": 0.7, "train_minutes": 1.0, "layout": slots}
    _json(d / "summary.json", {**rec, "records": [rec], "iteration": 3, "env_steps": 24576, "finished": finished})
    _checkpoints(d / "checkpoints", train_state, extras={"layout": {"window": np.arange(3, dtype=np.float32)}})
    _licensed(d)


def _all_text(folder: Path) -> str:
    return "".join(p.read_text(errors="replace") for p in folder.rglob("*") if p.is_file() and p.suffix in (".json", ".jsonl", ".csv"))


def test_portable_identity_is_the_same_on_two_machines(tmp_path):
    a = _cells(tmp_path / "a" / "runs", _clip(tmp_path / "a" / "clips"))
    b = _cells(tmp_path / "b" / "elsewhere", _clip(tmp_path / "b" / "data" / "motions"))
    for name in a:
        pa = publish.portable_identity(a[name].identity(), tmp_path / "a" / "runs")
        pb = publish.portable_identity(b[name].identity(), tmp_path / "b" / "elsewhere")
        assert pa == pb, name
        assert str(tmp_path) not in json.dumps(pa)
        assert pa["inputs"] == {"armchair": a[name].identity()["inputs"][a[name].motion.file]}
    physics = publish.cell_portable(a["summon_physics"])["command"]
    assert physics[physics.index("--motion") + 1] == "<motion:armchair>"
    assert physics[physics.index("--layout") + 1] == "<root>/table1/summon/armchair/s0"
    # the ablation's full cell is Table 1's inferact cell; other variants and methods are not
    ablation = _cells(tmp_path / "b" / "elsewhere", _clip(tmp_path / "b" / "data" / "motions"), suite="ablation")
    key = lambda c: publish.comparable(publish.cell_portable(c))  # noqa: E731
    assert key(ablation["full"]) == key(a["inferact"]) != key(a["inferact_posa"])
    assert key(ablation["no_pose_prior"]) != key(a["inferact"]) and key(a["summon"]) != key(a["summon_physics"])


def test_publish_then_restore_on_another_machine(trained, tmp_path):
    _, result = trained
    root_a, results = tmp_path / "a" / "runs", tmp_path / "results" / "table1_cpu"
    a = _cells(root_a, _clip(tmp_path / "a" / "clips"))
    fake_summon(a["summon"])
    fake_physics(a["summon_physics"], a["summon"], result.train_state)
    fake_layout(a["inferact"], result.train_state)
    for name in ("summon", "summon_physics", "inferact"):
        dest = publish.publish_cell(a[name], root_a, results)
        assert dest == results / "armchair" / name / "s0" and (dest / "record.json").is_file()
    assert not [p for p in results.parent.rglob("*") if ".tmp" in p.name]
    physics = results / "armchair" / "summon_physics" / "s0"
    record = json.loads((physics / "record.json").read_text())
    assert (record["method"], record["motion"], record["seed"], record["preset"]) == ("summon_physics", "armchair", 0, "cpu")
    assert record["commits"] == ["abc1234", "def5678"] and record["machine"]["machines"] == [{"cpu_model": "AMD EPYC", "cores": 2}]
    assert (record["machine"]["backend"], record["machine"]["threads"]) == ("native", 2)
    assert (record["train_minutes"], record["env_steps"], record["tracking_score"], record["success"]) == (1.5, 192, 0.5, 0.25)
    assert record["non_collision"] == 0.98 and record["finished"] is False and record["date"] == "2026-12-22"
    assert record["placements"] == [{"object": "chair_kitchen", "x": 0.1, "y": 1.0, "yaw": 3.0}]
    assert record["command"][:3] == ["inferact", "baseline", "summon-physics"] and record["command"][-2:] == ["--minutes", "30"]
    assert json.loads((physics / "layout.json").read_text())["slots"] == record["placements"]
    assert (physics / "learning_curve.csv").read_text().splitlines()[1:] == ["128,1.000,armchair,0.3000,0.1500",
                                                                              "192,1.500,armchair,0.5000,0.2500"]
    assert (physics / "learning_curve.png").is_file()
    layout_run = results / "armchair" / "inferact" / "s0"
    lrec = json.loads((layout_run / "record.json").read_text())
    assert (lrec["contact_rate"], lrec["env_steps"], lrec["finished"]) == (0.7, 24576, True)
    # the layout run's curve: its eval point (iteration 2 -> 16384 steps, 40 s between the windows) and the summary
    assert (layout_run / "learning_curve.csv").read_text().splitlines()[1:] == ["16384,0.667,armchair,0.4000,0.5000",
                                                                                 "24576,1.000,armchair,0.6000,1.0000"]
    assert json.loads((results / "armchair" / "summon" / "s0" / "record.json").read_text())["success"] == 1.0
    # run/: the small files and the latest checkpoint, slim; nothing that draws the motion, no machine paths
    files = {str(p.relative_to(physics / "run")) for p in (physics / "run").rglob("*") if p.is_file()}
    assert files == {"cell.json", "meta.json", "summary.json", "tracker/config.json", "tracker/metrics.jsonl",
                     "tracker/summary.json", "tracker/checkpoints/ckpt_0000000003/config.json",
                     "tracker/checkpoints/ckpt_0000000003/manifest.json", "tracker/checkpoints/ckpt_0000000003/state.npz"}
    assert ckpt.is_slim(physics / "run" / "tracker" / "checkpoints" / "ckpt_0000000003")
    lfiles = {str(p.relative_to(layout_run / "run")) for p in (layout_run / "run").rglob("*") if p.is_file()}
    assert {"generator.json", "pseudo_labels.csv", "layouts/armchair.json", "checkpoints/ckpt_0000000003/layout.npz"} <= lfiles
    published = [p for p in results.rglob("*") if p.is_file()]
    assert not [p for p in published if p.name in LICENSED or p.suffix in (".rrd", ".mp4", ".log") or "tensorboard" in p.parts
                or p.name == "media.json" or p.name.startswith("events.out")]
    assert not [p for p in published if p.suffix == ".png" and p.name != "learning_curve.png"]
    assert str(tmp_path) not in _all_text(results) and "/machine/a/" not in json.dumps(record)

    # machine B: other root, other clip folder; the record matches and restores into a folder that counts as done
    root_b = tmp_path / "b" / "runs"
    b = _cells(root_b, _clip(tmp_path / "b" / "clips"))
    for name in ("summon", "summon_physics", "inferact"):
        assert publish.published_state(b[name], root_b, results) == "match"
        assert check_cell(b[name]).done is False
        publish.restore_cell(b[name], root_b, results)
        state = check_cell(b[name])
        assert state.done and state.reason == "published", name
        assert json.loads((b[name].run_dir / "cell.json").read_text()) == b[name].identity()
    assert publish.published_state(b["inferact_posa"], root_b, results) == "none"
    config = json.loads((b["summon_physics"].run_dir / "tracker" / "config.json").read_text())
    assert config["motions"] == [b["summon_physics"].motion.spec] and config["layout"] == str(b["summon"].run_dir / "layout.json")
    restored = ckpt.latest_checkpoint(b["summon_physics"].run_dir / "tracker" / "checkpoints")
    with pytest.raises(InferactError, match="training cannot continue"):
        ckpt.check_trainable(restored)
    loaded = ckpt.load_checkpoint(restored, _template()[1])
    assert all(np.array_equal(x, y) for x, y in zip(_leaves(loaded.policy_params), _leaves(result.train_state.policy_params)))
    # the ablation's full cell on machine B reuses Table 1's inferact record
    full = _cells(root_b, b["inferact"].motion, suite="ablation")["full"]
    assert publish.matching_record(full, root_b, results) == layout_run


def _suite(root: Path, results: Path, published: Path, *extra) -> list[str]:
    return ["suite", "table1", "--preset", "smoke", "--methods", "summon_physics", "--root", str(root), "--results",
            str(results), "--publish", str(published), "--no-media", *extra]


def _fake_launches(monkeypatch) -> list:
    """The suite's launches, recorded and reported ok instead of run."""
    import inferact.harness.devices as devices
    from inferact.harness.devices import RunOutcome

    launched = []
    monkeypatch.setattr(devices, "launch_runs", lambda specs, **callbacks: launched.extend(specs) or
                        [RunOutcome(s, None, 0, 0.0) for s in specs])
    return launched


def _published_smoke_cells(tmp_path: Path, train_state, finished: bool, layout: bool = False, trainable: bool = False):
    """Machine A's smoke SUMMON and SUMMON in physics cells (and a finished layout cell), published into
    results/table1_cpu: (root, published folder, cells by method)."""
    import inferact.harness.suites as suites

    root, published = tmp_path / "a" / "runs", tmp_path / "results" / "table1_cpu"
    cells = {c.method.name: c for c in expand_suite("table1", "smoke", root=root, program=("inferact",))}
    suites.write_procedural_files([cells["summon"].motion])
    fake_summon(cells["summon"])
    fake_physics(cells["summon_physics"], cells["summon"], train_state, finished=finished)
    names = ["summon", "summon_physics"]
    if layout:
        fake_layout(cells["inferact"], train_state, finished=True)
        names.append("inferact")
    for name in names:
        publish.publish_cell(cells[name], root, published, trainable=trainable)
    return root, published, cells


def test_the_suite_restores_published_cells_and_retrains_a_changed_one(trained, tmp_path, monkeypatch, capsys):
    import dataclasses

    import inferact.harness.suites as suites
    from inferact.cli import main

    launched = _fake_launches(monkeypatch)
    root_a, published, cells_a = _published_smoke_cells(tmp_path, trained[1].train_state, finished=True)
    # machine B has the same procedural motion file (a clone copies nothing of runs/)
    root_b = tmp_path / "b" / "runs"
    shutil.copytree(root_a / "table1" / "motions", root_b / "table1" / "motions")

    assert main(_suite(root_b, tmp_path / "out", published)) == 0
    out = capsys.readouterr().out
    assert launched == []  # restored, not run
    assert "published: table1/summon/sit_h0.45_s0/s0" in out and "published: table1/summon_physics/sit_h0.45_s0/s0" in out
    table = (tmp_path / "out" / "table1.md").read_text()
    assert "| SUMMON in physics | 0.500 ± 0.000 | 0.250 ± 0.000 |" in table and "pending" not in table
    assert "| SUMMON in physics | sit_h0.45_s0 | 0.500 ± 0.000 | 0.250 ± 0.000 | 1.5 | 0.00M | 1 |" in table
    assert not (published / "sit_h0.45_s0" / "summon_physics" / "s0" / "run" / "published.json").exists()

    # another --set value: the SUMMON cell is still restored, SUMMON in physics is trained again
    smoke = suites.PRESETS["smoke"]
    monkeypatch.setitem(suites.PRESETS, "smoke", dataclasses.replace(smoke, tracker_set=smoke.tracker_set + ("ppo.seed=7",)))
    root_c = tmp_path / "c" / "runs"
    shutil.copytree(root_a / "table1" / "motions", root_c / "table1" / "motions")
    assert main(_suite(root_c, tmp_path / "out_c", published, "--no-train")) == 0
    out = capsys.readouterr().out
    assert "published table1/summon_physics/sit_h0.45_s0/s0 has another configuration; pending (--no-train)" in out
    assert launched == [] and "published: table1/summon/sit_h0.45_s0/s0" in out
    table = (tmp_path / "out_c" / "table1.md").read_text()
    assert "| SUMMON in physics | pending | pending | 0.61 | 0.68 | 0 + 1 pending |" in table
    assert "| SUMMON in physics | sit_h0.45_s0 | pending | pending | — | — | 0 + 1 pending |" in table
    assert "failed" not in table and "## Pending runs" in table
    # the earlier configuration's record is named beside its pending entry, with its numbers, and not counted
    entry = next(line for line in table.splitlines() if line.startswith("- `table1/summon_physics/sit_h0.45_s0/s0`"))
    assert "published under an earlier configuration (code " in entry and "tracking 0.500, success 0.250" in entry
    assert entry.endswith("not counted until rerun")
    assert "pending: table1/summon_physics/sit_h0.45_s0/s0 (published under an earlier configuration" in out
    main(_suite(root_c, tmp_path / "out_c", published))
    out = capsys.readouterr().out
    assert "it will be trained again" in out
    assert [s.name for s in launched] == ["table1/summon_physics/sit_h0.45_s0/s0"]


def test_a_trainable_cell_is_restored_as_published_or_continued_with_extend(trained, tmp_path, monkeypatch, capsys):
    """A budget-stopped cell published --trainable keeps critic and optimiser (not the envs); another machine restores
    it as published (done), or with --extend as a run of its own that the suite trains for --minutes more. A cell
    published slim cannot be continued (said so, restored at its budget); a finished one is published slim."""
    from inferact.cli import main

    launched = _fake_launches(monkeypatch)
    root_a, published, a = _published_smoke_cells(tmp_path, trained[1].train_state, finished=False, layout=True,
                                                  trainable=True)
    cell_dir = published / "sit_h0.45_s0" / "summon_physics" / "s0"
    record = json.loads((cell_dir / "record.json").read_text())
    assert record["trainable"] is True and record["finished"] is False
    kept = ckpt.latest_checkpoint(cell_dir / "run" / "tracker" / "checkpoints")
    assert not ckpt.is_slim(kept) and not ckpt.env_state_saved(kept)
    finished = published / "sit_h0.45_s0" / "inferact" / "s0"
    assert json.loads((finished / "record.json").read_text())["trainable"] is False
    assert ckpt.is_slim(ckpt.latest_checkpoint(finished / "run" / "checkpoints"))

    def machine(name):
        root = tmp_path / name / "runs"
        shutil.copytree(root_a / "table1" / "motions", root / "table1" / "motions")
        return root, {c.method.name: c for c in expand_suite("table1", "smoke", root=root, program=("inferact",))}

    def suite(root, *extra):
        return main(["suite", "table1", "--preset", "smoke", "--methods", "summon_physics", "--root", str(root),
                     "--results", str(root.parent / "out"), "--publish", str(published), "--no-media", *extra])

    root_b, b = machine("b")
    assert suite(root_b, "--minutes", "5") == 0  # not asked to extend: restored as published, not trained
    assert launched == [] and "published: table1/summon_physics/sit_h0.45_s0/s0" in capsys.readouterr().out
    assert suite(root_b, "--extend") != 0
    assert "--extend continues published cells for --minutes more" in capsys.readouterr().err
    root_c, c = machine("c")
    assert suite(root_c, "--extend", "--minutes", "5") == 0
    out = capsys.readouterr().out
    assert "table1/summon_physics/sit_h0.45_s0/s0: continues from its published checkpoint" in out
    assert [s.name for s in launched] == ["table1/summon_physics/sit_h0.45_s0/s0"]
    assert launched[0].command[-2:] == ("--minutes", "5")
    run = c["summon_physics"].run_dir
    assert not (run / "published.json").exists() and publish.holds_own_run(c["summon_physics"])
    assert ckpt.check_trainable(ckpt.latest_checkpoint(run / "tracker" / "checkpoints"))
    # its (here: untouched) run is published again, trainable
    assert json.loads((cell_dir / "record.json").read_text())["trainable"] is True

    # published slim: --extend says it cannot continue and restores it at its budget
    publish.publish_cell(a["summon_physics"], root_a, published)
    launched.clear()
    root_d, _ = machine("d")
    assert suite(root_d, "--extend", "--minutes", "5") == 0
    assert "cannot continue (published with an evaluation-only checkpoint" in capsys.readouterr().out and launched == []
    # a later call's checkpoint (interrupted before its summary) is not republished: the numbers are the older run's
    ts = trained[1].train_state
    tracker_ckpts = a["summon_physics"].run_dir / "tracker" / "checkpoints"
    later = ckpt.save_checkpoint(tracker_ckpts, ts.replace(step=ts.step * 0 + 4), CFG)
    assert suite(root_a, "--no-train", "--trainable") == 0
    assert json.loads((cell_dir / "record.json").read_text())["trainable"] is False
    shutil.rmtree(later)
    # the machine that trained it publishes it again, trainable, on a --trainable rebuild
    assert suite(root_a, "--no-train", "--trainable") == 0
    assert json.loads((cell_dir / "record.json").read_text())["trainable"] is True
    capsys.readouterr()
    # the record went on elsewhere: this machine's run, now behind it, is moved aside and the record restored
    record = json.loads((cell_dir / "record.json").read_text())
    (cell_dir / "record.json").write_text(json.dumps({**record, "env_steps": 10_000}))
    assert suite(root_a, "--no-train") == 0
    assert "its published record is ahead of this folder's run (0.01M against 0.00M env steps)" in capsys.readouterr().out
    assert a["summon_physics"].run_dir.with_name("s0.behind_192").is_dir()
    assert check_cell(a["summon_physics"]).reason == "published"
    # a changed configuration under --extend: refused before anything trains (training afresh would replace the record)
    import dataclasses

    import inferact.harness.suites as suites

    smoke = suites.PRESETS["smoke"]
    monkeypatch.setitem(suites.PRESETS, "smoke", dataclasses.replace(smoke, tracker_set=smoke.tracker_set + ("ppo.seed=7",)))
    launched.clear()
    root_e, _ = machine("e")
    assert suite(root_e, "--extend", "--minutes", "5") != 0 and launched == []
    assert "so --extend cannot continue it" in capsys.readouterr().err


def test_the_ablation_full_cell_names_the_table1_cell_to_extend(trained, tmp_path, monkeypatch, capsys):
    from inferact.cli import main

    launched = _fake_launches(monkeypatch)
    root_a, published, a = _published_smoke_cells(tmp_path, trained[1].train_state, finished=False)
    fake_layout(a["inferact"], trained[1].train_state, finished=False)
    publish.publish_cell(a["inferact"], root_a, published, trainable=True)
    root_b = tmp_path / "b" / "runs"
    shutil.copytree(root_a / "table1" / "motions", root_b / "ablation" / "motions")
    assert main(["suite", "ablation", "--preset", "smoke", "--methods", "full", "--root", str(root_b), "--results",
                 str(tmp_path / "out"), "--publish", str(published), "--no-media", "--extend", "--minutes", "5"]) == 0
    out = capsys.readouterr().out
    assert "ablation/full/sit_h0.45_s0/s0: reuses inferact's published record; extend that cell instead" in out
    assert launched == []


def test_paper_cells_publish_into_results_table1_paper_and_name_their_cards(trained, tmp_path, monkeypatch, capsys):
    """The paper preset publishes and restores by default in results/table1_paper (as cpu in results/table1_cpu);
    a cell continued over two lent GPUs names both cards; a --no-train rebuild on a CPU restores the GPU's cells
    (its config is the GPU's: MJX is named in the cell's command) and shows the rest pending in results/table1.md."""
    from inferact.cli import main
    from inferact.harness.suites import folder_motions
    from inferact.motion.motion import save_npz
    from inferact.motion.procedural import synthesize

    _, result = trained
    clips = tmp_path / "clips"
    clips.mkdir()
    save_npz(synthesize("sit", 0.45), clips / "my_sit.npz")
    root_a = tmp_path / "gpu" / "runs" / "paper"
    a = {c.name: c for c in expand_suite("table1", "paper", root=root_a, program=("inferact",), motions=folder_motions(clips))}
    summon, physics = a["table1/summon/my_sit/s0"], a["table1/summon_physics/my_sit/s0"]
    assert "env.backend=mjx" in physics.command
    fake_summon(summon)
    fake_physics(physics, summon, result.train_state, finished=True)
    h100, h200 = "gpu:NVIDIA H100 80GB HBM3 (x1)", "gpu:NVIDIA H200 (x1)"
    meta = _meta(physics)
    meta.update(device=h100, backend="mjx", threads=None)
    meta["segments"][0]["device"], meta["segments"][1]["device"] = h100, h200
    _json(physics.run_dir / "meta.json", meta)
    summary = json.loads(physics.summary_path.read_text())
    _json(physics.summary_path, {**summary, "device": h200})
    published = tmp_path / "results" / "table1_paper"  # where the suite publishes by default, from the repo root
    for cell in (summon, physics):
        publish.publish_cell(cell, root_a, published)
    record = json.loads((published / "my_sit" / "summon_physics" / "s0" / "record.json").read_text())
    assert record["preset"] == "paper" and record["machine"]["device"] == h200 and record["machine"]["devices"] == [h100, h200]

    monkeypatch.chdir(tmp_path)  # another machine: default root runs/paper, default publish and results folders
    argv = ["suite", "table1", "--preset", "paper", "--motions", str(clips), "--methods", "summon_physics,inferact",
            "--no-procedural", "--no-media", "--no-train", "--seeds", "0,1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "published: table1/summon/my_sit/s0" in out and "published: table1/summon_physics/my_sit/s0" in out
    assert "pending: table1/summon_physics/my_sit/s1" in out and "pending: table1/inferact/my_sit/s0" in out
    table = (tmp_path / "results" / "table1.md").read_text()
    assert "| SUMMON in physics | my_sit | 0.500 ± 0.000 | 0.250 ± 0.000 | 1.5 | 0.00M | 1 + 1 pending |" in table
    assert "| Ours | my_sit | pending | pending | — | — | 0 + 2 pending |" in table
    assert (tmp_path / "runs" / "paper" / "table1" / "summon_physics" / "my_sit" / "s0" / "published.json").is_file()


def test_pending_cells_are_pending_in_the_markdown_table(tmp_path):
    from inferact.harness.table import RunRecord, write_table

    cells = {c.method.name: c for c in expand_suite("table1", "smoke", root=tmp_path, program=("inferact",))}
    records = [RunRecord("inferact", "sit_h0.45_s0", 0, 0.7, 1.0, train_minutes=12.0, env_steps=3_000_000)]
    md, table, tex = write_table(records, [("summon", "SUMMON"), ("summon_physics", "SUMMON in physics"), ("inferact", "Ours")],
                                 tmp_path / "out", paper={}, failed=[cells["summon"]], pending=[cells["summon_physics"]])
    text = md.read_text()
    assert "| SUMMON in physics | pending | pending | — | — | 0 + 1 pending |" in text
    assert "| SUMMON | — | — | — | — | 0 + 1 failed |" in text
    assert "| Ours | sit_h0.45_s0 | 0.700 ± 0.000 | 1.000 ± 0.000 | 12.0 | 3.00M | 1 |" in text
    assert "- `table1/summon_physics/sit_h0.45_s0/s0`" in text.split("## Pending runs")[1]
    assert "0 + 1 pending" in tex.read_text()


@pytest.mark.slow
def test_a_restored_layout_run_loads_its_controller(layout_smoke_run, tmp_path):
    """A real (smoke) layout run, published and restored under another root: the evaluation path loads its slim
    checkpoint (value, optimiser and envs from the template) with the policy as trained."""
    from inferact.viz.trajectory import load_controller

    root_a, root_b, results = tmp_path / "a", tmp_path / "b", tmp_path / "results"
    cell_a = {c.method.name: c for c in expand_suite("table1", "smoke", root=root_a, program=("inferact",))}["inferact"]
    shutil.copytree(layout_smoke_run, cell_a.run_dir)
    mark_cell(cell_a)
    dest = publish.publish_cell(cell_a, root_a, results)
    full = ckpt.latest_checkpoint(cell_a.run_dir / "checkpoints")
    slim = ckpt.latest_checkpoint(dest / "run" / "checkpoints")
    assert slim.name == full.name and ckpt.is_slim(slim) and ckpt.checkpoint_extras(slim) == ("layout",)
    assert (slim / "state.npz").stat().st_size < (full / "state.npz").stat().st_size / 2
    cell_b = {c.method.name: c for c in expand_suite("table1", "smoke", root=root_b, program=("inferact",))}["inferact"]
    publish.restore_cell(cell_b, root_b, results)
    assert check_cell(cell_b).reason == "published"
    *_, params, names, _, layouts = load_controller(cell_b.run_dir)
    *_, trained_params, _, _, trained_layouts = load_controller(layout_smoke_run)
    assert all(np.array_equal(x, y) for x, y in zip(_leaves(params.policy), _leaves(trained_params.policy)))
    assert all(np.array_equal(x, y) for x, y in zip(_leaves(params.normalizer), _leaves(trained_params.normalizer)))
    assert layouts == trained_layouts and names == ["sit_h0.45_s0"]


@pytest.mark.slow
def test_a_budget_stopped_layout_cell_continues_on_another_machine(tmp_path):
    """A real (smoke) layout cell stopped by --minutes, published --trainable, continues under another root with
    --extend: more env steps, both segments in its record, its curve extended, and published trainable again."""
    from inferact.cli import main

    published = tmp_path / "results"
    argv = lambda root, *extra: ["suite", "table1", "--preset", "smoke", "--methods", "inferact", "--root", str(root),  # noqa: E731
                                 "--results", str(root.parent / "out"), "--publish", str(published), "--no-media", *extra]
    assert main(argv(tmp_path / "a" / "runs", "--minutes", "0.02", "--trainable")) == 0
    cell = published / "sit_h0.45_s0" / "inferact" / "s0"
    first = json.loads((cell / "record.json").read_text())
    assert first["finished"] is False and first["trainable"] is True
    shutil.rmtree(tmp_path / "a")  # a fresh machine has only what was published
    assert main(argv(tmp_path / "b" / "runs", "--minutes", "0.02", "--extend")) == 0
    second = json.loads((cell / "record.json").read_text())
    assert second["env_steps"] > first["env_steps"] and second["trainable"] is True
    assert set(first["commits"]) <= set(second["commits"]) and second["train_minutes"] > first["train_minutes"]
    meta = json.loads((cell / "run" / "meta.json").read_text())
    assert [s["status"] for s in meta["segments"]] == ["stopped", "stopped"], meta["segments"]
    rows = (cell / "learning_curve.csv").read_text().splitlines()
    assert rows[-1].startswith(f"{second['env_steps']},")


def test_the_controller_of_a_summon_physics_run_is_its_tracker(tmp_path):
    """summon-physics writes its own config.json (what the run is) beside tracker/: media and evaluation still
    read the tracker's, in a run trained here or restored from results/."""
    from inferact.viz.trajectory import controller_dir

    run = tmp_path / "run"
    _json(run / "tracker" / "config.json", {"ppo": {}, "env": {}})
    assert controller_dir(run) == run / "tracker"  # written before the run folder had a config.json
    _json(run / "config.json", {"kind": "summon_physics", "motion": "proc:sit:0.45", "seed": 0, "layout": "x"})
    assert controller_dir(run) == run / "tracker"
    layout_run = tmp_path / "layout"
    _json(layout_run / "config.json", {"variant": "full", "generator": {}, "ppo": {}})
    assert controller_dir(layout_run) == layout_run


def test_a_changed_default_is_another_configuration(trained, tmp_path):
    """The command alone does not define a run: a cell published with a configuration that today's code would not
    run its command with (a changed default, e.g. fewer object-contact geoms) is not reused."""
    root = tmp_path / "runs"
    cells = _cells(root, _clip(tmp_path / "clips"))
    results = tmp_path / "results"
    fake_summon(cells["summon"])
    fake_physics(cells["summon_physics"], cells["summon"], trained[1].train_state)
    publish.publish_cell(cells["summon_physics"], root, results)
    assert publish.published_state(cells["summon_physics"], root, results) == "match"
    config_path = cells["summon_physics"].run_dir / "tracker" / "config.json"
    config = json.loads(config_path.read_text())
    config["env"]["object_contact_geoms"] = config["env"]["object_contact_geoms"][:12]  # as runs before 2026-12-22
    config_path.write_text(json.dumps(config))
    publish.publish_cell(cells["summon_physics"], root, results)
    assert publish.published_state(cells["summon_physics"], root, results) == "differs"
    # what does not define the run leaves the digest alone: the budget, the derived pose bias, the clip's path
    config = publish.current_config(cells["summon_physics"])
    changed = json.loads(json.dumps(config))
    changed["ppo"]["max_train_seconds"], changed["motions"] = 60.0, ["/elsewhere/armchair.npy"]
    assert publish.config_digest(changed) == publish.config_digest(config)


def test_a_field_added_later_keeps_old_records_digest_only_at_its_old_value():
    """generator.normalize_advantages came after cells were published: a config holding its old behaviour (True)
    digests like a record written before the field existed, the other value does not."""
    from inferact.harness.publish import config_digest

    old = {"motions": ["armchair"], "generator": {"entropy_coef": 0.05}}
    same = {"motions": ["armchair"], "generator": {"entropy_coef": 0.05, "normalize_advantages": True}}
    other = {"motions": ["armchair"], "generator": {"entropy_coef": 0.05, "normalize_advantages": False}}
    assert config_digest(same) == config_digest(old)
    assert config_digest(other) != config_digest(old)


def test_a_run_folder_from_before_a_field_resumes_only_while_the_field_holds_its_old_value():
    """window_starts came after layout runs were written: a run folder's config.json without it is the same run as
    today's config at 'uniform' (it resumes; the digest agrees), not at 'episode'."""
    from inferact.harness.publish import config_digest
    from inferact.track.train_command import identity

    old = {"motions": ["armchair"], "hold_steps": 128, "ppo": {"max_train_seconds": 60.0}, "generator": {}}
    same, other = {**old, "window_starts": "uniform"}, {**old, "window_starts": "episode"}
    assert identity(same) == identity(old) and config_digest(same) == config_digest(old)
    assert identity(other) != identity(old) and config_digest(other) != config_digest(old)
    assert "window_starts" in same  # the caller's dict is left as it was


@pytest.mark.parametrize("keys", sorted(LEGACY_DEFAULT_KEYS))
def test_every_later_field_is_the_same_run_only_at_its_legacy_value(keys):
    """Each field of LEGACY_DEFAULT_KEYS: a config without it digests (and resumes) as the config with its legacy
    value, and not as one with another value (e.g. prior.height_scale 0 against 3)."""
    from inferact.harness.publish import config_digest
    from inferact.track.train_command import identity

    def with_value(value):
        d = {"motions": ["armchair"], "ppo": {}, "generator": {}, "prior": {}, "env": {}}
        node = d
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is not _ABSENT:
            node[keys[-1]] = value
        return d

    old, same, other = with_value(_ABSENT), with_value(LEGACY_DEFAULT_KEYS[keys]), with_value("another value")
    assert identity(same) == identity(old) and config_digest(same) == config_digest(old)
    assert config_digest(other) != config_digest(old)


_ABSENT = object()
