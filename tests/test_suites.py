"""Suites expand to the right runs (both presets, a motion folder); a changed run is refused; a killed tracker run resumes."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from inferact.errors import InferactError
from inferact.harness.suites import PRESETS, check_cell, expand_suite, folder_motions, mark_cell, procedural_suite
from inferact.motion.motion import save_npz
from inferact.motion.procedural import synthesize

PROGRAM = ("inferact",)


def _arg(command, flag):
    return command[command.index(flag) + 1]


def test_smoke_table1_is_one_sit_motion_one_seed(tmp_path):
    cells = expand_suite("table1", "smoke", root=tmp_path, program=PROGRAM)
    assert [c.method.name for c in cells] == ["summon", "summon_physics", "inferact_posa", "inferact"]
    assert {c.motion.name for c in cells} == {"sit_h0.45_s0"} and {c.seed for c in cells} == {0}
    by = {c.method.name: c for c in cells}
    assert by["inferact"].run_dir == tmp_path / "table1" / "inferact" / "sit_h0.45_s0" / "s0"
    assert by["inferact"].command[:3] == ("inferact", "layout", "train") and _arg(by["inferact"].command, "--variant") == "full"
    assert _arg(by["inferact_posa"].command, "--variant") == "posa_labels"
    assert _arg(by["summon"].command, "--motion") == str(tmp_path / "table1" / "motions" / "sit_h0.45_s0.npz")
    physics = by["summon_physics"].command
    assert physics[1:3] == ("baseline", "summon-physics") and _arg(physics, "--layout") == str(by["summon"].run_dir)
    for c in cells[1:]:  # sizes known to work on a 2-core CPU (the MJX env hangs at 32 envs x 16 steps)
        sets = dict(s.split("=") for s in c.command[c.command.index("--set") + 1:])
        assert int(sets["ppo.num_envs"]) <= 8 and int(sets["ppo.unroll_length"]) <= 4 and _arg(c.command, "--preset") == "smoke"


def test_paper_suites_cover_motions_and_seeds(tmp_path):
    proc = procedural_suite(PRESETS["paper"], tmp_path)
    table = expand_suite("table1", "paper", root=tmp_path, program=PROGRAM, motions=proc)
    motions = {"sit_h0.25_s0", "sit_h0.45_s0", "sit_h0.75_s0", "lie_h0.20_s0", "sit_lie_h0.45_s0"}
    assert {c.motion.name for c in table} == motions
    assert len([c for c in table if c.method.name == "summon"]) == 5  # kinematic SUMMON is deterministic: one run per motion
    assert len([c for c in table if c.method.name == "inferact"]) == 15 and len(table) == 5 + 3 * 15
    ablation = expand_suite("ablation", "paper", root=tmp_path, program=PROGRAM, motions=proc)
    assert len(ablation) == 5 * 5 * 3
    assert {_arg(c.command, "--variant") for c in ablation} == {"full", "no_pose_prior", "plain_rl", "no_contact_gate", "prior_paper_eq5"}
    # every physics run of the paper preset gets the same slot count (same controller network), MJX by name (its
    # record restores on a CPU too) and checkpoints without the envs' state (a cell moves between lent GPUs)
    sets = ("env.backend=mjx", "ppo.checkpoint_env_state=false", "env.num_slots=3")
    assert all(c.command[c.command.index("--set") + 1:] == sets for c in table + ablation if c.method.physics)
    assert PRESETS["paper"].seeds == (0, 1, 2)
    assert len({c.run_dir for c in table + ablation}) == len(table) + len(ablation)


def test_paper_preset_defaults_to_the_samp_clips_and_needs_them(tmp_path, monkeypatch):
    import inferact.harness.suites as suites

    preset = PRESETS["paper"]
    monkeypatch.setattr(suites, "DATA_MOTIONS", tmp_path / "nowhere")
    with pytest.raises(InferactError, match="--motions proc"):
        suites.evaluation_motions(preset, None, tmp_path)
    assert {m.name for m in suites.evaluation_motions(preset, "proc", tmp_path)} >= {"sit_h0.45_s0", "sit_lie_h0.45_s0"}
    assert suites.motions_source(PRESETS["smoke"], None) == suites.PROCEDURAL


def test_motion_folder_keeps_sit_and_lie_clips(tmp_path):
    folder = tmp_path / "clips"
    folder.mkdir()
    for kind, height in (("sit", 0.45), ("lie", 0.2), ("vault", 0.2)):
        save_npz(synthesize(kind, height), folder / f"my_{kind}.npz")
    (folder / "notes.txt").write_text("not a clip")
    motions = folder_motions(folder)
    assert [(m.name, m.kind) for m in motions] == [("my_lie", "lie"), ("my_sit", "sit")]
    cells = expand_suite("ablation", "smoke", motions_dir=folder, root=tmp_path, program=PROGRAM)
    assert len(cells) == 5 * 2 and {_arg(c.command, "--motion") for c in cells} == {str(folder / "my_lie.npz"), str(folder / "my_sit.npz")}
    assert all(_arg(c.command, "--crop") == "none" for c in cells)  # whole clips, approach walk included
    summon = expand_suite("table1", "smoke", motions_dir=folder, root=tmp_path, program=PROGRAM)[0]
    assert summon.method.name == "summon" and "--crop" not in summon.command
    with pytest.raises(InferactError, match="not a folder"):
        folder_motions(tmp_path / "missing")
    with pytest.raises(InferactError, match="unknown preset"):
        expand_suite("table1", "huge", root=tmp_path)
    with pytest.raises(InferactError, match="unknown suite"):
        expand_suite("table2", "smoke", root=tmp_path)


def test_finished_runs_are_reused_and_a_changed_config_is_refused(tmp_path):
    cell = expand_suite("table1", "smoke", root=tmp_path, program=PROGRAM)[2]
    assert not check_cell(cell).done
    mark_cell(cell)
    (cell.run_dir / "summary.json").write_text(json.dumps({"finished": False}))
    assert not check_cell(cell).done  # stopped early: the CLI resumes it
    (cell.run_dir / "summary.json").write_text(json.dumps({"finished": True}))
    assert check_cell(cell).done
    # the same folder asked for with other settings (e.g. the paper preset's PPO) is refused, not overwritten
    changed = expand_suite("table1", "paper", root=tmp_path, program=PROGRAM, motions=procedural_suite(PRESETS["paper"], tmp_path))
    other = next(c for c in changed if c.run_dir == cell.run_dir)
    with pytest.raises(InferactError, match="different config"):
        check_cell(other)


def _train_records(path: Path) -> list[int]:
    return [int(json.loads(line)["iteration"]) for line in path.read_text().splitlines()
            if line.strip() and json.loads(line)["kind"] == "train"]


@pytest.mark.slow
def test_killed_tracker_run_resumes_from_its_checkpoint(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "inferact", "track", "train", "--motion", "proc:sit:0.45", "--quiet", "--out", str(out),
               "--set", "ppo.num_envs=8", "ppo.unroll_length=4", "ppo.num_minibatches=2", "ppo.update_epochs=1",
               "ppo.num_timesteps=1280", "ppo.checkpoint_interval=1", "ppo.log_interval=1", "ppo.keep_checkpoints=100",
               "eval.num_rollouts=1", "eval_interval=0"]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.time() + 600
        while not (out / "checkpoints").is_dir() or not any((out / "checkpoints").iterdir()):
            assert proc.poll() is None, proc.stdout.read().decode()[-2000:]
            assert time.time() < deadline, "no checkpoint within 10 minutes"
            time.sleep(0.2)
        time.sleep(0.3)
        proc.kill()
    finally:
        proc.wait()
    assert not (out / "summary.json").exists(), "the run finished before it was killed; the test needs more iterations"
    saved = sorted(int(p.name.split("_")[1]) for p in (out / "checkpoints").iterdir() if p.name.startswith("ckpt_"))
    before = _train_records(out / "metrics.jsonl")
    before_text = (out / "metrics.jsonl").read_text()
    assert saved and max(saved) < 40
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    final = _train_records(out / "metrics.jsonl")
    # every iteration logged once: records after the resumed checkpoint were dropped, then redone
    assert final == list(range(1, 41)), final
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines() if line.strip()]
    assert [r["kind"] for r in records].count("warm_start") == 1  # the resumed call does not warm-start again
    # the rerun continued from a saved checkpoint (not from iteration 1): the records up to it are the killed run's own
    before_lines = [line for line in before_text.splitlines() if line.strip()]
    kept = [line for line in (out / "metrics.jsonl").read_text().splitlines() if line in before_lines]
    assert json.loads(kept[0])["kind"] == "warm_start"  # once, from the first call: the rerun resumed, not restarted
    kept = kept[1:]
    assert kept and len(kept) in saved and len(kept) <= max(saved), (saved, before, len(kept))
    assert json.loads((out / "train_state.json").read_text())["iteration"] == 40
    assert json.loads((out / "summary.json").read_text())["finished"]


def test_table1_comparison_rrd_has_the_reference_and_every_physics_method(tmp_path):
    from inferact.viz.trajectory import Trajectory
    from inferact.harness.suite_cli import write_comparison_rrd
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.types import Layout, Placement, Slot

    cells = expand_suite("table1", "smoke", root=tmp_path, program=PROGRAM)
    ref = synthesize("sit", 0.45)
    layout = Layout((Slot("chair_dining", Placement(0.0, 1.0, 3.1)),))
    for c in cells:
        if c.method.physics:
            c.run_dir.mkdir(parents=True)
            Trajectory(ref.name, ref.fps, ref.qpos[:40], ref.qpos[:40], {}, layout).save(c.run_dir / "trajectory.npz")
    path = write_comparison_rrd(cells, cells[0].motion, ref, layout, {o.name: o for o in builtin_objects()},
                                tmp_path / "comparison.rrd")
    from test_recording import rrd_rows  # tests/ is on sys.path (rootdir conftest)

    trees = {e.split("/")[2] for e in rrd_rows(path) if e.startswith("/world/") and e.count("/") >= 3}
    assert trees == {"reference", "summon_physics", "inferact_posa", "inferact"}


def test_budget_and_curve_interval_go_to_the_launch_not_the_identity(tmp_path, monkeypatch):
    import inferact.harness.devices as devices
    from inferact.cli import build_parser
    from inferact.harness.suite_cli import run_cells, select_methods

    launched = []
    monkeypatch.setattr(devices, "launch_runs", lambda specs, **callbacks: launched.extend(specs) or [])
    cells = select_methods(expand_suite("table1", "smoke", root=tmp_path, program=PROGRAM), "inferact,summon_physics")
    assert [c.method.name for c in cells] == ["summon", "summon_physics", "inferact"]  # physics brings its SUMMON cell
    run_cells(cells, PROGRAM, minutes=30, curve_interval=25)
    by = {s.name.split("/")[1]: s.command for s in launched}
    assert "--minutes" not in by["summon"] and by["summon_physics"][-2:] == ("--minutes", "30")
    args = build_parser().parse_args(list(by["inferact"][1:]))
    assert "curve_interval=25" in args.set and args.minutes == 30.0
    assert all(json.loads((c.run_dir / "cell.json").read_text()) == c.identity() for c in cells)
    assert "curve_interval=25" not in json.dumps(cells[2].identity())


def test_presets_keep_their_cells_in_separate_default_roots(tmp_path):
    """Smoke and cpu cells share folder names (suite/method/motion/seed) but not configurations: without --root
    the cpu suite must not land in the smoke suite's runs/, where it would be refused as a different run."""
    from inferact.harness.suite_cli import default_root

    folder = tmp_path / "clips"
    folder.mkdir()
    save_npz(synthesize("sit", 0.45), folder / "my_sit.npz")
    motions = folder_motions(folder)
    roots = {p: tmp_path / default_root(p) for p in PRESETS}
    assert roots["smoke"] == tmp_path / "runs"  # the README's smoke paths (runs/table1/results/) stay as they are
    dirs = {p: {c.run_dir for c in expand_suite("table1", p, root=roots[p], program=PROGRAM, motions=motions)} for p in PRESETS}
    assert all(dirs.values())
    for p in PRESETS:
        for q in PRESETS:
            if p != q:
                assert not dirs[p] & dirs[q], (p, q)


def test_seeds_option_picks_the_physics_cells_seeds(tmp_path, capsys):
    """``--seeds 1``: every physics cell at seed 1 only (kinematic SUMMON keeps its one seedless s0 cell); nothing
    is trained with --no-train, every cell is pending."""
    from inferact.cli import main

    argv = ["suite", "table1", "--preset", "smoke", "--no-train", "--no-media", "--root", str(tmp_path / "runs"),
            "--results", str(tmp_path / "out")]
    assert main(argv + ["--seeds", "1"]) == 0
    out = capsys.readouterr().out
    pending = sorted(line.split()[1] for line in out.splitlines() if line.startswith("pending: "))
    assert pending == ["table1/inferact/sit_h0.45_s0/s1", "table1/inferact_posa/sit_h0.45_s0/s1",
                       "table1/summon/sit_h0.45_s0/s0", "table1/summon_physics/sit_h0.45_s0/s1"]
    assert "x seeds [1]" in out and "seeds [1])" in (tmp_path / "out" / "table1.md").read_text()
    assert not list((tmp_path / "runs" / "table1").glob("*/*/s*"))  # no run folder made
    for bad, fragment in (("-1", "-1 is below 0"), ("x", "'x' is not an integer"), ("", "is empty"), ("0,1,0", "given twice")):
        assert main(argv + ["--seeds", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: --seeds") and fragment in err, err


def test_ablation_rebuild_with_every_cell_pending_removes_an_earlier_figure(tmp_path, capsys):
    """An ablation figure left from cells of an earlier configuration is removed when today's cells are all
    pending, so the folder never shows their numbers as today's."""
    from inferact.cli import main

    out = tmp_path / "out"
    out.mkdir()
    for name in ("ablation_curves.png", "ablation_curves.csv"):
        (out / name).write_text("from an earlier configuration")
    argv = ["suite", "ablation", "--preset", "smoke", "--no-train", "--no-media", "--root", str(tmp_path / "runs"),
            "--results", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "no curve yet" in printed and printed.count("removed ") == 2
    assert not (out / "ablation_curves.png").exists() and not (out / "ablation_curves.csv").exists()
