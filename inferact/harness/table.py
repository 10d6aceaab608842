"""Table 1 from a suite's run folders: tracking score and success rate per method, next to the paper's numbers.

One record per run (method, motion, seed, tracking score, success) is read from the run's
summary; rows aggregate them as mean ± std (population std, over seeds and motions together),
a second table per motion. Kinematic SUMMON has no tracking score and its success is its
non-collision score >= 0.85 (as its ``summon.json`` reports it). A cell whose run failed (no summary
after the suite ran it) is counted in its row's ``n_failed`` and named under the table, never dropped. A cell
that is pending (neither run nor published: ``--no-train``, or not reached) is counted in ``n_pending`` and
shown as ``pending``: never as a number (it has none yet) and never as failed (nothing went wrong).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from inferact.errors import InferactError
from inferact.runs.atomic import atomic_write_text

DASH = "—"
PENDING = "pending"
PAPER_TABLE = Path(__file__).resolve().parents[2] / "paper" / "table1.json"
CSV_COLUMNS = ("method", "label", "tracking_score", "tracking_score_std", "success_rate", "success_rate_std",
               "paper_tracking_score", "paper_success_rate", "n_runs", "n_failed", "placement_error_m")
"""``placement_error_m`` is empty where no ground truth is known (clips); the .md and .tex show it only where it is."""


@dataclass(frozen=True)
class RunRecord:
    """The Table 1 numbers of one run."""

    method: str
    motion: str
    seed: int
    tracking_score: float | None
    success: float
    placement_error: float | None = None
    """Metres from the placed object to the ground-truth one (mean over ground-truth objects), where known."""
    train_minutes: float | None = None
    """Training wall minutes of a physics run (its summary's); None for kinematic SUMMON."""
    env_steps: int | None = None
    """Env steps a physics run trained for; None for kinematic SUMMON."""


@dataclass(frozen=True)
class Row:
    """One aggregated row (a method, optionally one motion)."""

    method: str
    label: str
    motion: str | None
    tracking_score: float | None
    tracking_score_std: float | None
    success_rate: float | None
    """None only in a row whose every run failed."""
    success_rate_std: float | None
    n_runs: int
    paper_tracking_score: float | None = None
    paper_success_rate: float | None = None
    placement_error: float | None = None
    n_failed: int = 0
    """Cells of the row whose run failed (no summary): not in the means, shown beside ``n_runs``."""
    n_pending: int = 0
    """Cells of the row neither run nor published yet: not in the means, shown beside ``n_runs``."""
    train_minutes: float | None = None
    """Mean training minutes of the row's runs (None when none has any)."""
    env_steps: float | None = None
    """Mean env steps of the row's runs (None when none has any)."""


SUMMON_CAPSULES = ("summon_capsules", "SUMMON (scored on capsules)")
"""The extra row: kinematic SUMMON's success on the humanoid's thin capsules instead of the SMPL-dense body (the
score the project used first; kept so the two can be compared)."""


def _mean_or_none(values) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def record_from_summary(method: str, kind: str, motion: str, seed: int, summary: dict) -> RunRecord:
    """A :class:`RunRecord` from a run's ``summary.json`` (``summon.json`` for kinematic SUMMON)."""
    if kind == "summon":
        err = _mean_or_none(e.get("position_error") for e in summary.get("placement_error") or [])
        return RunRecord(method, motion, seed, None, float(bool(summary["success"])), err)
    if kind == "layout" and "records" in summary:
        rec = next((r for r in summary["records"] if r["motion"] == motion), summary["records"][0])
        err = _mean_or_none(rec.get("placement_errors_m", [rec.get("placement_error_m")]))
        return RunRecord(method, motion, seed, float(rec["tracking_score"]), float(rec["success"]), err,
                         _float_or_none(rec.get("train_minutes")), _int_or_none(summary.get("env_steps")))
    return RunRecord(method, motion, seed, float(summary["tracking_score"]), float(summary["success"]),
                     train_minutes=_float_or_none(summary.get("train_minutes")), env_steps=_int_or_none(summary.get("env_steps")))


def _float_or_none(value) -> float | None:
    return None if value is None else float(value)


def _int_or_none(value) -> int | None:
    return None if value is None else int(value)


def collect_records(cells) -> tuple[list, list]:
    """Records of every suite cell with a summary, and the cells without one (after a suite ran them: failed).
    A kinematic SUMMON cell also gives a :data:`SUMMON_CAPSULES` record (its old, capsule-surface score) when it
    has one."""
    records, missing = [], []
    for cell in cells:
        if not cell.summary_path.is_file():
            missing.append(cell)
            continue
        summary = json.loads(cell.summary_path.read_text())
        records.append(record_from_summary(cell.method.name, cell.method.kind, cell.motion.name, cell.seed, summary))
        if cell.method.kind == "summon" and summary.get("non_collision_capsules") is not None:
            records.append(RunRecord(SUMMON_CAPSULES[0], cell.motion.name, cell.seed, None,
                                     float(summary["non_collision_capsules"] >= 0.85), records[-1].placement_error))
    return records, missing


def load_paper(path: str | Path = PAPER_TABLE) -> dict[str, dict]:
    """``paper/table1.json`` rows by method name."""
    data = json.loads(Path(path).read_text())
    return {r["method"]: r for r in data["rows"]}


def _stats(values: Sequence[float | None]) -> tuple[float | None, float | None]:
    vals = [v for v in values if v is not None]
    if not vals:
        return None, None
    return float(np.mean(vals)), float(np.std(vals))


def failed_keys(cells) -> list[tuple[str, str, int]]:
    """(method, motion, seed) of failed (or pending) cells; a kinematic SUMMON cell's capsule-surface row shares its fate."""
    keys = []
    for c in cells:
        keys.append((c.method.name, c.motion.name, c.seed))
        if c.method.kind == "summon":
            keys.append((SUMMON_CAPSULES[0], c.motion.name, c.seed))
    return keys


def aggregate(records: Iterable[RunRecord], methods: Sequence[tuple[str, str]], paper: dict[str, dict] | None = None,
              per_motion: bool = False, failed: Sequence[tuple[str, str, int]] = (),
              pending: Sequence[tuple[str, str, int]] = ()) -> list[Row]:
    """Rows in ``methods`` order ((name, label) pairs); per motion too when asked (motions in first-seen order).

    ``failed`` / ``pending``: (method, motion, seed) of cells whose run failed / that are neither run nor published;
    each is counted in its row's ``n_failed`` / ``n_pending``, and a method with only those still gets a row (no
    numbers)."""
    records = list(records)
    paper = paper or {}
    rows = []
    for name, label in methods:
        mine = [r for r in records if r.method == name]
        lost = [k for k in failed if k[0] == name]
        waiting = [k for k in pending if k[0] == name]
        motions = dict.fromkeys([r.motion for r in mine] + [k[1] for k in lost] + [k[1] for k in waiting])
        groups = [(None, mine, lost, waiting)] if not per_motion else [
            (m, [r for r in mine if r.motion == m], [k for k in lost if k[1] == m], [k for k in waiting if k[1] == m])
            for m in motions]
        for motion, group, group_lost, group_waiting in groups:
            if not group and not group_lost and not group_waiting:
                continue
            t, t_std = _stats([r.tracking_score for r in group])
            s, s_std = _stats([r.success for r in group])
            p = paper.get(name, {})
            rows.append(Row(name, label, motion, t, t_std, s, s_std, len(group),
                            p.get("tracking_score"), p.get("success_rate"), _mean_or_none(r.placement_error for r in group),
                            n_failed=len(group_lost), n_pending=len(group_waiting),
                            train_minutes=_mean_or_none(r.train_minutes for r in group),
                            env_steps=_mean_or_none(r.env_steps for r in group)))
    return rows


def _runs(row: Row) -> str:
    return f"{row.n_runs}" + (f" + {row.n_failed} failed" if row.n_failed else "") + \
        (f" + {row.n_pending} {PENDING}" if row.n_pending else "")


def _waiting(row: Row) -> bool:
    """A row with nothing but pending cells: its numbers read ``pending``."""
    return row.n_pending > 0 and row.n_runs == 0 and row.n_failed == 0


def _pm(mean: float | None, std: float | None, sep: str = " ± ") -> str:
    return DASH if mean is None else f"{mean:.3f}{sep}{std:.3f}"


def _num(value: float | None) -> str:
    return DASH if value is None else f"{value:.2f}"


def _minutes(value: float | None) -> str:
    return DASH if value is None else f"{value:.1f}"


def _steps(value: float | None) -> str:
    return DASH if value is None else f"{value / 1e6:.2f}M"


def format_markdown(rows: Sequence[Row], motion_rows: Sequence[Row], title: str, failed_names: Sequence[str] = (),
                    pending_names: Sequence[str] = (), pending_notes: dict[str, str] | None = None) -> str:
    errors = any(r.placement_error is not None for r in rows)  # ground truth known (procedural motions)
    err_head, err_rule = (" Placement error (m) |", "---|") if errors else ("", "")

    def err(r):
        return f" {_num(r.placement_error)} |" if errors else ""

    def score(r, mean, std):
        return PENDING if _waiting(r) else _pm(mean, std)

    lines = [f"# {title}", "",
             "Mean ± std over every run of a method (seeds × motions). SUMMON (kinematic) has no tracking score; "
             "its success is non-collision ≥ 0.85, scored on an SMPL-dense inflated body (paper/protocol.md); the "
             "row 'scored on capsules' is the same runs scored on the humanoid's thin capsules instead."
             + (" Placement error: metres from the placed object to the ground-truth one." if errors else ""), "",
             "| Method | Tracking score | Success rate | Paper tracking score | Paper success rate |" + err_head + " Runs |",
             "|---|---|---|---|---|" + err_rule + "---|"]
    for r in rows:
        lines.append(f"| {r.label} | {score(r, r.tracking_score, r.tracking_score_std)} | "
                     f"{score(r, r.success_rate, r.success_rate_std)} | "
                     f"{_num(r.paper_tracking_score)} | {_num(r.paper_success_rate)} |{err(r)} {_runs(r)} |")
    lines += ["", "## Per motion", "",
              "| Method | Motion | Tracking score | Success rate |" + err_head + " Minutes | Env steps | Runs |",
              "|---|---|---|---|" + err_rule + "---|---|---|"]
    for r in motion_rows:
        lines.append(f"| {r.label} | {r.motion} | {score(r, r.tracking_score, r.tracking_score_std)} | "
                     f"{score(r, r.success_rate, r.success_rate_std)} |{err(r)} {_minutes(r.train_minutes)} | "
                     f"{_steps(r.env_steps)} | {_runs(r)} |")
    if failed_names:
        lines += ["", "## Failed runs", "", "No summary after the suite ran them (see each folder's `run.log`); they are "
                  "counted as failed above, not in the means:", ""] + [f"- `{n}`" for n in failed_names]
    if pending_names:
        notes = pending_notes or {}
        lines += ["", "## Pending runs", "", "Neither run nor published under today's configuration yet (`--no-train`, or "
                  "not reached); counted as pending above, not in the means:", ""] \
            + [f"- `{n}`" + (f": {notes[n]}" if n in notes else "") for n in pending_names]
    return "\n".join(lines) + "\n"


def _cell(value: float | None) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4f}"


def format_csv(rows: Sequence[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow([r.method, r.label, _cell(r.tracking_score), _cell(r.tracking_score_std), _cell(r.success_rate),
                    _cell(r.success_rate_std), _cell(r.paper_tracking_score), _cell(r.paper_success_rate), r.n_runs,
                    r.n_failed, _cell(r.placement_error)])
    return buf.getvalue()


def _tex_escape(text: str) -> str:
    return text.replace("\\", r"\textbackslash{}").replace("_", r"\_").replace("&", r"\&").replace("%", r"\%")


def _tex_pm(mean: float | None, std: float | None) -> str:
    return "--" if mean is None else f"${mean:.3f} \\pm {std:.3f}$"


def format_tex(rows: Sequence[Row], motion_rows: Sequence[Row], caption: str) -> str:
    """A booktabs table; ``caption`` is LaTeX already (escape plain text with :func:`_tex_escape`)."""
    def paper(v):
        return "--" if v is None else f"{v:.2f}"

    errors = any(r.placement_error is not None for r in rows)  # ground truth known (procedural motions), as in the .md

    def err(r):
        return f" & {paper(r.placement_error)}" if errors else ""

    cols = 7 if errors else 6
    lines = [r"\begin{table}[t]", r"\centering", f"\\begin{{tabular}}{{lcccc{'c' if errors else ''}r}}", r"\toprule",
             r"Method & Tracking score & Success rate & Paper tracking & Paper success"
             + (r" & Placement error (m)" if errors else "") + r" & Runs \\", r"\midrule"]
    for r in rows:
        lines.append(f"{_tex_escape(r.label)} & {_tex_pm(r.tracking_score, r.tracking_score_std)} & "
                     f"{_tex_pm(r.success_rate, r.success_rate_std)} & {paper(r.paper_tracking_score)} & "
                     f"{paper(r.paper_success_rate)}{err(r)} & {_runs(r)} \\\\")
    lines += [r"\midrule", f"\\multicolumn{{{cols}}}{{l}}{{\\emph{{Per motion}}}} \\\\"]
    for r in motion_rows:
        lines.append(f"{_tex_escape(r.label)} ({_tex_escape(str(r.motion))}) & {_tex_pm(r.tracking_score, r.tracking_score_std)} & "
                     f"{_tex_pm(r.success_rate, r.success_rate_std)} & &{err(r)} & {_runs(r)} \\\\")
    lines += [r"\bottomrule", r"\end{tabular}", f"\\caption{{{caption}}}", r"\label{tab:table1}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def write_table(records: Sequence[RunRecord], methods: Sequence[tuple[str, str]], out_dir: str | Path,
                title: str = "Table 1", paper: dict[str, dict] | None = None, stem: str = "table1",
                failed: Sequence = (), pending: Sequence = (), pending_notes: dict[str, str] | None = None) -> list[Path]:
    """Write ``<stem>.md``, ``.csv`` and ``.tex`` into ``out_dir``; returns their paths.

    ``failed``: the suite cells whose run failed (see :func:`collect_records`), shown as failed in their rows;
    ``pending``: the cells neither run nor published, shown as pending; ``pending_notes``: cell name -> a line the
    .md adds to its pending entry (a record published under an earlier configuration)."""
    if not records and not failed and not pending:
        raise InferactError("no finished runs to tabulate; run the suite first (make reproduce-table1)")
    paper = load_paper() if paper is None else paper
    keys, waiting = failed_keys(failed), failed_keys(pending)
    rows = aggregate(records, methods, paper, failed=keys, pending=waiting)
    motion_rows = aggregate(records, methods, paper, per_motion=True, failed=keys, pending=waiting)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.md", out / f"{stem}.csv", out / f"{stem}.tex"]
    atomic_write_text(paths[0], format_markdown(rows, motion_rows, title, [c.name for c in failed], [c.name for c in pending],
                                                   pending_notes))
    atomic_write_text(paths[1], format_csv(rows))
    atomic_write_text(paths[2], format_tex(rows, motion_rows, f"{_tex_escape(title)}: tracking score and success rate (mean $\\pm$ std over seeds and motions)"))
    return paths
