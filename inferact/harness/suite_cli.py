"""``inferact suite table1|ablation|media``: run (or reuse) a suite's runs, then write its results and media.

``table1``: SUMMON, SUMMON in physics, INFERACT w/ POSA labels and INFERACT on the evaluation
motions x seeds -> ``table1.md/.csv/.tex``, a recording and a video per physics run and a
comparison video per motion. ``ablation``: the four layout variants -> ``ablation_curves.png/.csv``.
Every run is a subprocess of an existing CLI, started by an executor
(:mod:`inferact.harness.executors`: local GPUs / CPU, or a Ray cluster); finished runs are reused, a folder holding a run
with a different command line is refused before anything starts. Finished cells are published
(``--publish DIR``, results/table1_cpu for the cpu preset, results/table1_paper for paper;
:mod:`inferact.harness.publish`) and restored from there on any machine instead of trained again; ``--no-train`` builds the tables and media from the finished and
published cells alone. ``media RUN_DIR`` writes one run's ``trajectory.npz``, ``recording.rrd``, ``video.mp4``
(and a layout run's plots).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Iterator

from inferact.errors import InferactError
from inferact.runs.atomic import atomic_path, atomic_write_json
from inferact.harness.suites import SUITES, TABLE1_METHODS

COMPARE_METHODS = (("reference", "reference"),) + tuple((m.name, m.label) for m in TABLE1_METHODS if m.physics)
"""Panels of a comparison video: the reference, then every Table 1 method that simulates, under the table's names."""
PAPER_VIDEO_MOTIONS = 3
"""Comparison videos copied to ``results/videos/`` (paper preset only)."""


@contextlib.contextmanager
def open_executor(config: "ExecutorConfig") -> Iterator["Executor"]:
    """The executor of ``config``, connected for the block (Ray: disconnected, and a local Ray stopped, after it)."""
    from inferact.harness.executors import LocalExecutor

    config.check()
    if config.kind == "local":
        yield LocalExecutor()
        return
    from inferact.harness.ray_executor import RayExecutor

    with RayExecutor(config) as executor:
        yield executor


def _media_fresh(run_dir: Path) -> bool:
    stamp = run_dir / "media.json"
    summary = run_dir / "summary.json"
    if not (stamp.is_file() and summary.is_file() and (run_dir / "recording.rrd").is_file() and (run_dir / "video.mp4").is_file()):
        return False
    return json.loads(stamp.read_text()).get("summary_mtime") == summary.stat().st_mtime


def cell_jobs(cells, minutes: float | None = None, curve_interval: int | None = None) -> list:
    """One :class:`~inferact.harness.executors.Job` per cell: SUMMON cells in phase 0, the rest in phase 1, and
    each SUMMON-in-physics cell after the SUMMON cell whose layout it reads (when that one runs in this call)."""
    from inferact.harness.devices import RunSpec
    from inferact.harness.executors import Job

    summon = {(c.suite, c.motion.name): c.name for c in cells if c.method.kind == "summon"}
    jobs = []
    for c in cells:
        curve = (f"curve_interval={curve_interval}",) if (curve_interval and c.method.kind == "layout") else ()
        budget = ("--minutes", f"{minutes:g}") if (minutes and c.method.physics) else ()
        after = (summon[(c.suite, c.motion.name)],) if c.method.kind == "summon_physics" and (c.suite, c.motion.name) in summon else ()
        jobs.append(Job(RunSpec(c.name, c.command + curve + budget, log_path=c.run_dir / "run.log"),
                        phase=0 if c.method.kind == "summon" else 1, after=after))
    return jobs


def run_cells(cells, program: tuple[str, ...], minutes: float | None = None, curve_interval: int | None = None,
              executor=None) -> tuple[list, list]:
    """Run every pending cell on ``executor`` (default: the local one); returns (ran, failed) outcomes.

    SUMMON cells come first (SUMMON in physics reads their layout). ``minutes``: each physics run trains at
    most this long in this call (``--minutes``; not part of the cell's identity, so the next call resumes the
    stopped runs). ``curve_interval``: layout runs evaluate their curve point every this many iterations
    (appended to the run's ``--set``; give the same value on every call). One progress line counts the cells."""
    from inferact.harness.executors import LocalExecutor
    from inferact.harness.progress import SuiteProgress
    from inferact.harness.suites import check_cell, mark_cell

    states = [check_cell(c) for c in cells]  # refuses a changed config before any run starts
    for s in states:
        if s.done:
            print(f"{'published' if s.reason == 'published' else 'already finished'}: {s.cell.name}")
    pending = [s.cell for s in states if not s.done]
    ran, failed = [], []
    if not pending:
        return ran, failed
    for c in pending:
        mark_cell(c)
    progress = SuiteProgress(total=len(cells), done=len(cells) - len(pending))
    progress.show()
    try:
        outcomes = (executor or LocalExecutor()).run(cell_jobs(pending, minutes, curve_interval), progress)
    finally:
        progress.close()
    for outcome in outcomes:
        (ran if outcome.ok else failed).append(outcome)
    return ran, failed


def run_media_jobs(cells, program: tuple[str, ...], width: int, height: int, executor=None) -> list:
    """``inferact suite media`` for every finished physics cell whose media are missing or stale; returns failures."""
    from inferact.harness.devices import RunSpec
    from inferact.harness.executors import Job, LocalExecutor
    from inferact.harness.progress import SuiteProgress

    jobs = []
    for c in cells:
        if c.method.physics and c.summary_path.is_file() and not _media_fresh(c.run_dir):
            jobs.append(Job(RunSpec(f"media {c.name}", program + ("suite", "media", str(c.run_dir), "--width", str(width),
                                                                "--height", str(height)), log_path=c.run_dir / "media.log")))
    if not jobs:
        return []
    progress = SuiteProgress(total=len(jobs), label="media")
    try:
        outcomes = (executor or LocalExecutor()).run(jobs, progress)
    finally:
        progress.close()
    return [o for o in outcomes if not o.ok]


def _reference_motion(motion):
    """The evaluation motion at the control rate (30 Hz), cropped as the runs saw it; no JAX import here."""
    from inferact.motion.load import load_motion

    if motion.spec.startswith("proc:"):
        from inferact.motion.procedural import synthesize

        parts = motion.spec.split(":")
        return synthesize(parts[1], float(parts[2]), seed=int(parts[3]) if len(parts) == 4 else 0, fps=30.0)
    return load_motion(motion.spec, fps=30.0, crop="auto" if motion.crop == "auto" else None)


def runs_commit(run_dirs) -> str:
    """The commit(s) the runs' latest segments ran (short, ``+dirty`` when tracked files differed), for video titles."""
    commits = []
    for d in run_dirs:
        meta = Path(d) / "meta.json"
        segments = json.loads(meta.read_text()).get("segments") if meta.is_file() else None
        if segments:
            last = segments[-1]
            commits.append(f"{(last.get('commit') or 'unknown')[:7]}{'+dirty' if last.get('dirty') else ''}")
    commits = list(dict.fromkeys(commits))
    return ("commit " + commits[0]) if len(commits) == 1 else ("commits " + ", ".join(commits)) if commits else "commit unknown"


def write_comparisons(cells, root: Path, suite: str, width: int, height: int, copy_to: Path | None,
                      preset: str = "smoke") -> list[Path]:
    """``<root>/<suite>/compare/<motion>/comparison.mp4`` (+ ``.rrd``): the reference and every method of
    :data:`COMPARE_METHODS` (seed-0 runs), a method without a rollout shown as a panel saying so."""
    from inferact.viz.trajectory import Trajectory
    from inferact.scene.catalogue import builtin_objects
    from inferact.scene.ground_truth import layout_from_ground_truth
    from inferact.viz.run_media import Panel, episode_end, write_comparison_video

    objects = {o.name: o for o in builtin_objects()}
    by_key = {(c.method.name, c.motion.name, c.seed): c for c in cells}
    motions = list(dict.fromkeys(c.motion for c in cells))
    written = []
    for i, motion in enumerate(motions):
        trajs, dirs = {}, []
        for method, _ in COMPARE_METHODS[1:]:
            cell = by_key.get((method, motion.name, 0))
            if cell is not None and (cell.run_dir / "trajectory.npz").is_file():
                trajs[method] = Trajectory.load(cell.run_dir / "trajectory.npz")
                dirs.append(cell.run_dir)
        if not trajs:
            print(f"compare {motion.name}: skipped (no seed-0 physics run has a trajectory yet)")
            continue
        ref = _reference_motion(motion)
        ref_layout, gt_objects = layout_from_ground_truth(ref, list(objects.values())) if ref.layout else (None, {})
        table = {**objects, **gt_objects}
        panels = [Panel("reference", ref.qpos, ref_layout)]
        for method, label in COMPARE_METHODS[1:]:
            t = trajs.get(method)
            cell = by_key.get((method, motion.name, 0))
            ran = cell is not None and (cell.run_dir / "meta.json").is_file()  # a pending cell never started
            why = "no rollout (run failed)" if ran else "no rollout (pending)"
            panels.append(Panel(label, None, None, why) if t is None else Panel(label, t.qpos, t.layout, episode_end(t)))
        title = (motion.name, f"{'Table 1' if suite == 'table1' else suite}, preset {preset}, seed 0, {runs_commit(dirs)}")
        out = root / suite / "compare" / motion.name / "comparison.mp4"
        n = write_comparison_video(out, panels, table, ref.fps, width, height, title=title)
        print(f"compare {motion.name}: {out} ({n} frames)")
        written.append(out)
        written.append(write_comparison_rrd(cells, motion, ref, ref_layout, table, out.with_suffix(".rrd")))
        if copy_to is not None and i < PAPER_VIDEO_MOTIONS:
            copy_to.mkdir(parents=True, exist_ok=True)
            with atomic_path(copy_to / f"{motion.name}.mp4") as tmp:
                shutil.copyfile(out, tmp)
    return written


def write_comparison_rrd(cells, motion, ref, ref_layout, objects, path: Path) -> Path:
    """``comparison.rrd`` beside the video: the reference and every physics method's seed-0 rollout with a trajectory."""
    from inferact.viz.trajectory import Trajectory
    from inferact.viz.compare_recording import write_comparison_recording

    panels = [("reference", "reference", ref.qpos, ref_layout)]
    for c in cells:
        traj_path = c.run_dir / "trajectory.npz"
        if c.motion.name == motion.name and c.seed == 0 and c.method.physics and traj_path.is_file():
            traj = Trajectory.load(traj_path)
            panels.append((c.method.name, c.method.label, traj.qpos, traj.layout))
    return write_comparison_recording(path, motion.name, panels, objects, ref.fps)


def default_root(preset: str) -> str:
    """Where a suite's run folders go without --root: runs/ for smoke, runs/<preset>/ for the others, so the
    cells of two presets (same folder names, other configurations) never meet in one folder."""
    return "runs" if preset == "smoke" else f"runs/{preset}"


def _results_dir(args, suite: str) -> Path:
    if args.results:
        return Path(args.results)
    # smoke outputs are not results: keep them next to the runs unless told otherwise (cpu outputs carry their preset)
    return Path("results") if args.preset in ("paper", "cpu") else Path(args.root) / suite / "results"


def _stem(stem: str, preset: str) -> str:
    """Output names of the cpu preset carry it (``results/table1_cpu.md``): they sit in results/ beside the paper's."""
    if preset != "cpu":
        return stem
    if stem.endswith("_procedural"):
        return stem[:-len("_procedural")] + "_cpu_procedural"
    return stem + "_cpu"


PUBLISHED = {"cpu": Path("results") / "table1_cpu", "paper": Path("results") / "table1_paper"}
"""Where each preset's finished cells are published by default (the smoke preset's are not results)."""


def publish_dir(args) -> Path | None:
    """Where finished cells are published and restored from: ``--publish``, else :data:`PUBLISHED` of the preset
    (results/table1_cpu, results/table1_paper; both suites: the ablation's 'full' cell reuses Table 1's 'inferact');
    none for smoke or with --no-publish."""
    if args.no_publish:
        return None
    if args.publish:
        return Path(args.publish)
    return PUBLISHED.get(args.preset)


def pending_notes(cells, root: Path, published: Path | None) -> dict[str, str]:
    """Cell name -> why a pending cell has a published folder that is not counted (an earlier configuration's)."""
    if published is None:
        return {}
    from inferact.harness.publish import superseded_note

    return {c.name: note for c in cells if (note := superseded_note(c, root, published)) is not None}


def table_cells(cells, ran: set[str], no_train: bool, published: Path | None, root: Path) -> tuple[list, list]:
    """(cells the tables and media read, pending cells). Pending: neither run in this call nor published and, with
    ``--no-train``, neither finished nor published (a budget-stopped run of this machine only counts once published)."""
    from inferact.harness.publish import MATCH, published_state
    from inferact.harness.suites import check_cell

    read, pending = [], []
    for c in cells:
        if no_train:
            done = check_cell(c).done or (published is not None and c.summary_path.is_file()
                                          and published_state(c, root, published) == MATCH)
        else:
            done = c.summary_path.is_file() or c.name in ran
        (read if done else pending).append(c)
    return read, pending


def _clips_label(source: Path, preset) -> str:
    """How a table's title names its clips: the shared SAMP folder by its place beside the checkout (not this
    machine's path), and whether the physics runs saw them whole or cropped (Preset.crop)."""
    from inferact.harness.suites import DATA_MOTIONS

    where = "the SAMP clips (../shared/data/motions)" if Path(source).resolve() == DATA_MOTIONS.resolve() else f"the clips of {Path(source).name}/"
    return f"{where}, {'whole' if preset.crop == 'none' else 'cropped to their interaction windows'}"


def select_methods(cells, methods: str | None):
    """The cells of the comma-separated ``methods`` (all when None); SUMMON in physics brings the SUMMON cell it reads."""
    if methods is None:
        return cells
    names = {c.method.name for c in cells}
    chosen = {m.strip() for m in methods.split(",") if m.strip()}
    if not chosen:
        raise InferactError(f"--methods {methods!r} names no method; leave it out for all, or name some of "
                            f"{', '.join(dict.fromkeys(c.method.name for c in cells))}")
    unknown = sorted(chosen - names)
    if unknown:
        raise InferactError(f"--methods: unknown method {unknown[0]!r}; this suite has {', '.join(dict.fromkeys(c.method.name for c in cells))}")
    if "summon_physics" in chosen:
        chosen.add("summon")
    return [c for c in cells if c.method.name in chosen]


def parse_seeds(text: str) -> tuple[int, ...]:
    """``--seeds 0,1``: distinct non-negative training seeds, in the order given (kinematic SUMMON keeps its one seedless cell)."""
    from inferact.runs.cli_checks import parse_int_list

    seeds = parse_int_list(text, "--seeds", minimum=0)
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise InferactError(f"--seeds: seed {repeated[0]} is given twice; give each seed once, e.g. --seeds 0,1")
    return tuple(seeds)


def cmd_suite(args) -> int:
    from inferact.harness.suites import (PROCEDURAL, SUITES, check_cell, evaluation_motions, expand_suite, get_preset,
                                         motions_source, procedural_suite, write_procedural_files)

    from inferact.runs.cli_checks import check_output_folder

    started = time.perf_counter()
    suite = args.suite_command
    if args.root is None:
        args.root = default_root(args.preset)
    preset = get_preset(args.preset)
    if args.seeds is not None:  # before any folder is probed: a bad list is one line and writes nothing
        preset = dataclasses.replace(preset, seeds=parse_seeds(args.seeds))
    program = (sys.executable, "-m", "inferact")
    root = check_output_folder(args.root, "--root")
    check_output_folder(_results_dir(args, suite), "--results")  # an unwritable output is refused before any run
    source = motions_source(preset, args.motions)  # missing data: one-line error naming --motions proc
    motions = evaluation_motions(preset, args.motions, root, suite)
    if args.minutes is not None and not 0 < args.minutes < float("inf"):
        raise InferactError(f"--minutes must be a finite number > 0, got {args.minutes}")
    if args.publish and args.no_publish:
        raise InferactError("--publish DIR and --no-publish contradict each other; pass one of them")
    if args.no_train and args.minutes is not None:
        raise InferactError("--minutes is a training budget and --no-train trains nothing; pass one of them")
    if args.extend and (args.minutes is None or args.no_train):
        raise InferactError("--extend continues published cells for --minutes more; pass --minutes N (and not --no-train)")
    if (args.extend or args.trainable) and (args.no_publish or publish_dir(args) is None):
        raise InferactError("--extend and --trainable work on published cells; pass --publish DIR (smoke publishes nowhere by default)")
    if args.curve_interval is not None and not args.curve_interval >= 1:
        raise InferactError(f"--curve-interval must be >= 1 iteration, got {args.curve_interval}")
    from inferact.harness.executors import ExecutorConfig

    # bad executor options, and Ray missing for --executor ray, are one line here, before any work
    executor_config = ExecutorConfig(args.executor, args.address, args.cpus_per_cell, args.retries).check()
    cells = select_methods(expand_suite(suite, preset, root=root, program=program, motions=motions), args.methods)
    # Table 1 on clips keeps the procedural suite beside it: its ground truth gives the placement error
    proc_motions = procedural_suite(preset, root, suite) if suite == "table1" and source != PROCEDURAL and not args.no_procedural else []
    proc_cells = select_methods(expand_suite(suite, preset, root=root, program=program, motions=proc_motions),
                                args.methods) if proc_motions else []
    results = _results_dir(args, suite)
    published = publish_dir(args)
    if published is not None:
        check_output_folder(published, "--publish")
    print(f"suite {suite} ({preset.name}): {len(cells)} runs over {len(motions)} motions "
          f"({', '.join(m.name for m in motions)}) x seeds {list(preset.seeds)}; runs under {root / suite}")
    if proc_cells:
        print(f"  + {len(proc_cells)} runs on the procedural motions ({', '.join(m.name for m in proc_motions)}) for "
              f"table1_procedural (--no-procedural skips them)")
    from inferact.runs.run_dir import run_folder_lock

    # one suite at a time writes a root's suite folder (its cells each lock their own run folder too)
    with run_folder_lock(root / suite, "--root"), open_executor(executor_config) as executor:
        if executor.describe_cluster():
            print(executor.describe_cluster())
        write_procedural_files(motions + proc_motions)  # first: a procedural cell's identity hashes its file
        if published is not None:
            from inferact.harness.publish import publish_finished, restore_published

            restore_published(cells + proc_cells, root, published, training=not args.no_train, extend=args.extend)
        if args.no_train:
            ran, failed = [], []
            for cell in cells + proc_cells:
                state = check_cell(cell)  # a folder holding another run is still refused
                if state.done:
                    print(f"{'published' if state.reason == 'published' else 'already finished'}: {cell.name}")
        else:
            ran, failed = run_cells(cells + proc_cells, program, args.minutes, args.curve_interval, executor)
        ran_names = {o.spec.name for o in ran}
        publish_failed = publish_finished(cells + proc_cells, ran_names, root, published, lambda cell: check_cell(cell).done,
                                          trainable=args.trainable or args.extend) if published is not None else []
        readable, pending = table_cells(cells + proc_cells, ran_names | {o.spec.name for o in failed}, args.no_train,
                                        published, root)
        media_failed = [] if args.no_media else run_media_jobs(readable, program, *preset.media_size, executor=executor)
    outputs = []
    what = "procedural motions (NOT the paper's SAMP clips)" if source == PROCEDURAL else _clips_label(source, preset)
    if suite == "table1":
        from inferact.harness.table import SUMMON_CAPSULES, collect_records, write_table

        if not args.no_media:
            outputs += write_comparisons(cells, root, suite, *preset.media_size,
                                         copy_to=results / "videos" if args.preset == "paper" else None, preset=preset.name)
        for these, stem, label in ((cells, "table1", what), (proc_cells, "table1_procedural", "procedural motions")):
            if not these:
                continue
            waiting = [c for c in these if c in pending]
            records, missing = collect_records([c for c in these if c not in pending])
            for cell in missing:
                print(f"no summary: {cell.name} (failed; in the table as failed)")
            notes = pending_notes(waiting, root, published)
            for cell in waiting:
                print(f"pending: {cell.name} ({notes.get(cell.name, 'neither run nor published')}; in the table as pending)")
            if records or missing or waiting or stem == "table1":
                title = f"Table 1 (preset {preset.name}, {label}, seeds {list(preset.seeds)})"
                rows = [(m.name, m.label) for m in SUITES[suite]]
                outputs += write_table(records, rows[:1] + [SUMMON_CAPSULES] + rows[1:], results, title=title,
                                       stem=_stem(stem, preset.name), failed=missing, pending=waiting,
                                       pending_notes=notes)
    else:
        from inferact.harness.curves import cells_caption, variant_curves, write_curves

        lost = [c for c in cells if not c.summary_path.is_file() and c not in pending]
        for cell in lost:
            print(f"no summary: {cell.name} (failed; its variant's label says so)")
        for cell in pending:
            print(f"pending: {cell.name} (neither run nor published; its variant's label says so)")
        curves = variant_curves(cells, lost, pending)
        if any(points for _, points in curves.values()) or not pending:
            drawn = [c for c in cells if c not in pending and c not in lost]
            outputs += write_curves(curves, results, title=f"Ablation ({preset.name}, {what})",
                                    stem=_stem("ablation_curves", preset.name),
                                    caption=cells_caption("inferact " + " ".join(sys.argv[1:]), drawn))
        else:
            print("no curve yet: every layout run of the ablation is pending (nothing published); no figure written")
            # a figure left from earlier would show cells of another configuration as if they were today's
            for old in (results / f"{_stem('ablation_curves', preset.name)}{ext}" for ext in (".png", ".csv")):
                if old.is_file():
                    old.unlink()
                    print(f"removed {old} (its cells are pending under today's configuration)")
    elapsed = time.perf_counter() - started
    for path in outputs:
        print(f"wrote {path}")
    print(f"suite {suite} done in {elapsed / 60:.1f} min ({elapsed:.0f} s)")
    if failed or media_failed or publish_failed:
        print(f"{len(failed)} run(s), {len(media_failed)} media job(s) and {len(publish_failed)} publication(s) failed; "
              "see their logs", file=sys.stderr)
        return 1
    return 0


def method_label(run_dir: Path) -> str:
    """What a run's video calls it: its suite method's label (``cell.json``), else its variant or 'tracker'."""
    cell = run_dir / "cell.json"
    if cell.is_file():
        ident = json.loads(cell.read_text())
        labels = {m.name: m.label for m in SUITES.get(ident.get("suite"), ())}
        if ident.get("method") in labels:
            return labels[ident["method"]]
    from inferact.runs.run_kind import run_kind

    config = json.loads((run_dir / "config.json").read_text()) if (run_dir / "config.json").is_file() else {}
    kind = run_kind(config) if config else ("summon_physics" if (run_dir / "tracker").is_dir() else "track")
    if kind == "layout":
        return f"layout run ({config.get('variant')})"
    return {"summon_physics": "SUMMON in physics", "summon": "SUMMON"}.get(kind, "tracker")


def cmd_media(args) -> int:
    from inferact.viz.trajectory import run_trajectories
    from inferact.scene.catalogue import builtin_objects
    from inferact.viz.run_media import read_pseudo_labels, training_series, write_run_recording, write_run_video

    from inferact.runs.cli_checks import check_output_folder
    from inferact.viz.render import check_render_size

    run_dir = Path(args.run_dir)
    summary = run_dir / "summary.json"
    if not summary.is_file():
        raise InferactError(f"{run_dir} has no summary.json; finish its training first")
    check_render_size(args.width, args.height)
    check_output_folder(run_dir, "RUN_DIR")  # media are derived from the run and are rewritten on every call
    objects = {o.name: o for o in builtin_objects()}
    trajs = run_trajectories(run_dir)  # one compiled rollout per run; each clip from frame 0
    layout_run = (run_dir / "generator.json").is_file()
    distribution = json.loads((run_dir / "generator.json").read_text()) if layout_run else None
    for i, traj in enumerate(trajs):
        suffix = "" if i == 0 else f"_{traj.motion}"
        traj.save(run_dir / f"trajectory{suffix}.npz")
        labels = read_pseudo_labels(run_dir / "pseudo_labels.csv", traj.motion) if layout_run else None
        slot = distribution["motions"][i]["slots"][0] if distribution else None
        write_run_recording(run_dir / f"recording{suffix}.rrd", traj, objects, pseudo_labels=labels,
                            training=training_series(run_dir / "metrics.jsonl", traj.motion) if layout_run else None,
                            generator_slot=slot)
        n = write_run_video(run_dir / f"video{suffix}.mp4", traj, objects, args.width, args.height,
                            label=f"{method_label(run_dir)}: {traj.motion}")
        print(f"{traj.motion}: {traj.num_frames} frames simulated; video {n} frames")
    if layout_run:
        from inferact.viz.plots import plot_contact_values, plot_object_probabilities

        plot_object_probabilities(distribution, run_dir / "object_probabilities.png")
        plot_contact_values({t.motion: read_pseudo_labels(run_dir / "pseudo_labels.csv", t.motion) for t in trajs},
                            run_dir / "contact_values.png", fps=trajs[0].fps)
    atomic_write_json(run_dir / "media.json", {"summary_mtime": summary.stat().st_mtime, "size": [args.width, args.height]})
    print(f"wrote media in {run_dir}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("suite", help="paper artefacts: Table 1 and the ablation curves from (reused) suite runs",
                       description="The paper's artefacts from suites of runs: table1, ablation, and one run's media.")
    s = p.add_subparsers(dest="suite_command", metavar="SUITE", required=True)
    for name, help_text in (("table1", "SUMMON / SUMMON in physics / INFERACT w/ POSA / INFERACT -> table1.md, .csv, .tex"),
                            ("ablation", "full / no_pose_prior / plain_rl / no_contact_gate -> ablation_curves.png, .csv")):
        t = s.add_parser(name, help=help_text,
                         description=f"{help_text}. Every run is a subprocess of an existing command in its own folder under "
                                     "--root; finished runs are reused, unfinished ones resume, a folder holding a different "
                                     "run is refused before anything starts. Rerun the same command after an interrupt.")
        t.add_argument("--preset", default="smoke", choices=("smoke", "cpu", "paper"),
                       help="smoke: one short procedural sit, 1 seed, tiny PPO (2-core CPU); paper: the SAMP sit / lie "
                            "clips of ../shared/data/motions x 3 seeds (plus the procedural suite for table1_procedural)")
        t.add_argument("--motions", default=None, help="a folder of clips (.npy / .npz; its sit / lie clips run whole), or "
                                                        "'proc' for the procedural motions (default: paper -> the SAMP clips, smoke -> proc)")
        t.add_argument("--methods", default=None, help="comma-separated subset of the suite's methods, e.g. full,plain_rl")
        t.add_argument("--seeds", default=None, metavar="S,S",
                       help="comma-separated training seeds of the physics cells, e.g. 0,1 (default: the preset's: smoke "
                            "and cpu 0, paper 0,1,2); kinematic SUMMON has one seedless cell either way")
        t.add_argument("--minutes", type=float, default=None,
                       help="train each physics run at most this long in this call; rerun to continue (equal budgets)")
        t.add_argument("--curve-interval", type=int, default=None,
                       help="layout runs: a curve point every N iterations (default: num_iterations / 10; set it with --minutes)")
        t.add_argument("--no-procedural", action="store_true", help="table1 on clips: skip the procedural runs of table1_procedural")
        t.add_argument("--root", "--storage", dest="root", default=None, metavar="DIR",
                       help="where run folders go (default runs/ at --preset smoke, runs/PRESET/ otherwise); with --executor ray on several machines, a shared "
                            "filesystem every node mounts at the same path (a relative path is taken from the current "
                            "folder, which must then be on it too)")
        t.add_argument("--executor", default="local", choices=("local", "ray"),
                       help="local: the runs as subprocesses of this machine, one per GPU (one at a time on a CPU); ray: "
                            "each run a Ray task on the cluster at --address (or on a local Ray started for the call), "
                            "retried from its checkpoint when its worker dies (needs pip install -e '.[ray]')")
        t.add_argument("--address", default=None, metavar="ADDR",
                       help="ray: the cluster's head (the address `ray start --head` prints, or auto for the cluster this "
                            "machine belongs to); default: start a local Ray for this call")
        t.add_argument("--cpus-per-cell", type=int, default=1, metavar="N",
                       help="ray, CPU-only cluster: CPUs each run reserves (default 1); a native-physics run uses every core "
                            "of its node, so the nodes' core count runs one per node (on a cluster with GPUs each run takes 1 GPU)")
        t.add_argument("--retries", type=int, default=2, metavar="N",
                       help="ray: reruns of a run whose worker or process died, each resuming from its checkpoint (default 2)")
        t.add_argument("--results", default=None, help="output folder (default: results/ for paper and cpu (table1_cpu.md, ...), runs/<suite>/results/ for smoke)")
        t.add_argument("--no-media", action="store_true", help="skip recordings, videos and plots")
        t.add_argument("--publish", default=None, metavar="DIR",
                       help="publish every finished (or budget-stopped) cell into DIR/<motion>/<method>/s<seed>/ and "
                            "restore the cells published there instead of training them (default: results/table1_cpu "
                            "for --preset cpu, results/table1_paper for paper, none for smoke)")
        t.add_argument("--no-publish", action="store_true", help="neither publish nor restore published cells")
        t.add_argument("--trainable", action="store_true",
                       help="publish each budget-stopped physics cell with a checkpoint training continues from (critic "
                            "and optimiser kept, the envs' state not: about 10 MB instead of 2.5), so that a later call on "
                            "any machine can --extend it; a cell trained here and published slim before is published again")
        t.add_argument("--extend", action="store_true",
                       help="continue every selected cell published --trainable at its budget for --minutes more (from "
                            "its checkpoint, on freshly reset envs; its schedules count env steps) and publish it again "
                            "with every segment's commit and minutes; implies --trainable")
        t.add_argument("--no-train", action="store_true",
                       help="train nothing: tables and media from the finished and published cells only, every other "
                            "cell pending")
        t.set_defaults(func=cmd_suite)
    m = s.add_parser("media", help="one trained run's trajectory.npz, recording.rrd, video.mp4 (+ a layout run's plots)",
                     description="Roll out a finished run's controller from frame 0 of each clip and write trajectory.npz, "
                                 "recording.rrd and video.mp4 (and a layout run's object-probability and contact-value "
                                 "plots) into its folder; media.json, written last, marks them as done.")
    m.add_argument("run_dir", help="a finished tracker / layout / summon-physics run folder (holding summary.json)")
    m.add_argument("--width", type=int, default=320, help="video width in pixels, a multiple of 16 (default 320)")
    m.add_argument("--height", type=int, default=240, help="video height in pixels, a multiple of 16 (default 240)")
    m.set_defaults(func=cmd_media)
