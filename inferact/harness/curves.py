"""The ablation figure: tracking score vs controller update, one line per variant, shaded across seeds.

Each layout run's ``metrics.jsonl`` holds an ``eval`` record every ``num_iterations // curve_points``
controller iterations: the current generator's most probable layout evaluated as Table 1 evaluates
(deterministic policy, every clip from its first frame, r_t = 0 after a fall), per motion; a run's
curve is their mean over motions. (The ``window`` records, averages of r_t over the exploring policy's
auto-reset steps, barely penalise a layout that makes the character fall and are not used here.) Runs of one variant
(seeds x motions) are combined at each update iteration: mean line, min-max band; past the last iteration that
every run of a variant reached, its mean over the runs still going is drawn faded.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from inferact.errors import InferactError
from inferact.runs.atomic import atomic_savefig, atomic_write_text

CSV_COLUMNS = ("variant", "label", "iteration", "tracking_score_mean", "tracking_score_std", "tracking_score_min",
               "tracking_score_max", "n_runs")


def run_curve(run_dir: str | Path) -> dict[int, float]:
    """Iteration -> tracking score (mean over the run's motions) from a layout run's ``metrics.jsonl``."""
    path = Path(run_dir) / "metrics.jsonl"
    curve = {}
    if not path.is_file():
        return curve
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        rec = json.loads(line)
        if rec.get("kind") == "eval":
            curve[int(rec["iteration"])] = float(np.mean(list(rec["tracking_score"].values())))
    return curve


def combine(curves: Sequence[dict[int, float]]) -> list[dict]:
    """Per iteration (sorted): mean, std, min, max and how many runs reached it."""
    iterations = sorted(set().union(*curves)) if curves else []
    out = []
    for it in iterations:
        vals = np.array([c[it] for c in curves if it in c])
        out.append({"iteration": it, "mean": float(vals.mean()), "std": float(vals.std()), "min": float(vals.min()),
                    "max": float(vals.max()), "n": int(len(vals))})
    return out


def variant_curves(cells, failed=(), pending=()) -> dict[str, tuple[str, list[dict]]]:
    """Method name -> (label, combined curve) over the cells' run folders (methods in cell order).

    ``failed`` / ``pending``: cells whose run failed / that are neither run nor published (no curve is read from
    them); their variant's label says how many (e.g. ``full (1 run failed)``, ``plain RL (2 runs pending)``), so a
    curve made of fewer runs than the suite has is never taken for a whole one."""
    groups: dict[str, tuple[str, list]] = {}
    skipped = {c.run_dir for c in pending}
    for cell in cells:
        label, runs = groups.setdefault(cell.method.name, (cell.method.label, []))
        curve = run_curve(cell.run_dir) if cell.run_dir not in skipped else {}
        if curve:
            runs.append(curve)

    def counts(these) -> dict[str, int]:
        out: dict[str, int] = {}
        for cell in these:
            out[cell.method.name] = out.get(cell.method.name, 0) + 1
        return out

    def note(n: int, what: str) -> str:
        return f"{n} run{'s' if n > 1 else ''} {what}"

    lost, waiting = counts(failed), counts(pending)
    out = {}
    for name, (label, runs) in groups.items():
        notes = [note(n[name], what) for n, what in ((lost, "failed"), (waiting, "pending")) if name in n]
        out[name] = (label + (f" ({', '.join(notes)})" if notes else ""), combine(runs))
    return out


def format_csv(curves: dict[str, tuple[str, list[dict]]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for name, (label, points) in curves.items():
        for p in points:
            w.writerow([name, label, p["iteration"], f"{p['mean']:.5f}", f"{p['std']:.5f}", f"{p['min']:.5f}",
                        f"{p['max']:.5f}", p["n"]])
    return buf.getvalue()


STYLES = (("-", "o", 9), ("--", "s", 7.5), ("-.", "^", 7), (":", "D", 5.5), ((0, (5, 1, 1, 1)), "v", 5))
"""(line style, hollow marker, marker size) per variant: two variants whose curves coincide (the smoke suite's 'full'
and 'no contact gate' differ in the fifth digit) still both show, the dashes over the solid line, a smaller marker
inside a larger one."""
TITLE_CHARS = 64
"""Characters per title line: longer titles wrap instead of running off both sides of the figure."""


def curves_figure(curves: dict[str, tuple[str, list[dict]]], title: str = "Ablation", caption: str = ""):
    """The matplotlib figure of ``curves``: a line (mean) and band (min-max) per variant, integer iteration ticks;
    ``caption`` (where the runs come from: :func:`cells_caption`) in small type below."""
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    faded_label = "faded: mean of the runs still going"
    for i, (name, (label, points)) in enumerate(curves.items()):
        if not points:
            continue
        style, marker, size = STYLES[i % len(STYLES)]
        # a mean over fewer runs (the shorter ones have stopped) is not the same curve: it would jump where a
        # run ends (chair_mo's 8.6M steps against armchair's 21M in one cpu cell each), so it is drawn faded
        every = max(p["n"] for p in points)
        whole = [p for p in points if p["n"] == every]
        partial = [p for p in points if p["n"] < every and p["iteration"] > whole[-1]["iteration"]] if whole else points
        x = [p["iteration"] for p in whole]
        line, = ax.plot(x, [p["mean"] for p in whole], linestyle=style, marker=marker, markersize=size,
                        markerfacecolor="none", markeredgewidth=1.5, linewidth=1.8, label=label, zorder=3 + i)
        ax.fill_between(x, [p["min"] for p in whole], [p["max"] for p in whole], color=line.get_color(), alpha=0.15)
        if partial:
            tail = whole[-1:] + partial
            ax.plot([p["iteration"] for p in tail], [p["mean"] for p in tail], linestyle=style, marker=marker,
                    markersize=size * 0.7, markerfacecolor="none", linewidth=1.0, alpha=0.4, color=line.get_color(),
                    label=faded_label, zorder=2)
            faded_label = None  # one legend entry for every faded tail
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # iterations are whole: no 2.5 between two points
    ax.set_xlabel("controller update iteration")
    ax.set_ylabel("tracking score")
    ax.set_title("\n".join(textwrap.wrap(f"{title}: mean, shaded min-max over runs", TITLE_CHARS)), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, framealpha=0.85)
    lines = [w for line in caption.splitlines() for w in textwrap.wrap(line, 120)] if caption else []
    fig.tight_layout(rect=(0, 0.025 * len(lines), 1, 1))
    if lines:
        fig.text(0.01, 0.005, "\n".join(lines), fontsize=5.5, family="monospace", va="bottom")
    return fig


def cells_caption(command: str, cells) -> str:
    """The command that drew the figure, then per run folder with a meta.json: its cell, commit(s) and machine."""
    from inferact.runs.run_dir import provenance_line, read_meta

    rows = [command]
    for cell in cells:
        meta = read_meta(cell.run_dir) if cell.run_dir.is_dir() else None
        if meta:
            rows.append(f"{cell.method.name}/{cell.motion.name}/s{cell.seed}: {provenance_line(meta)}")
    return "\n".join(rows)


def write_curves(curves: dict[str, tuple[str, list[dict]]], out_dir: str | Path, title: str = "Ablation",
                 stem: str = "ablation_curves", caption: str = "") -> list[Path]:
    """Write ``<stem>.csv`` and ``<stem>.png`` (:func:`curves_figure`); returns their paths."""
    if not any(points for _, points in curves.values()):
        raise InferactError("no layout run has a curve point (an 'eval' record) yet; run the ablation suite first (make ablation-curves)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = out / f"{stem}.csv", out / f"{stem}.png"
    atomic_write_text(csv_path, format_csv(curves))
    fig = curves_figure(curves, title, caption)
    import matplotlib.pyplot as plt

    atomic_savefig(fig, png_path, dpi=120)
    plt.close(fig)
    return [png_path, csv_path]
