"""Table 1 formatter: golden md / csv / tex on a fixed set of run summaries, and reading summaries per method."""

import csv
import json
import io
from pathlib import Path

import pytest

from inferact.errors import InferactError
from inferact.harness.table import CSV_COLUMNS, RunRecord, aggregate, load_paper, record_from_summary, write_table

GOLDEN = Path(__file__).parent / "golden"
METHODS = [("summon", "SUMMON"), ("summon_physics", "SUMMON in physics"), ("inferact_posa", "Ours w/ POSA"), ("inferact", "Ours")]
RECORDS = [
    RunRecord("summon", "sit_h0.45_s0", 0, None, 1.0),
    RunRecord("summon", "lie_h0.20_s0", 0, None, 0.0),
    RunRecord("summon_physics", "sit_h0.45_s0", 0, 0.5, 0.5),
    RunRecord("summon_physics", "sit_h0.45_s0", 1, 0.7, 1.0),
    RunRecord("summon_physics", "lie_h0.20_s0", 0, 0.3, 0.0),
    RunRecord("inferact", "sit_h0.45_s0", 0, 0.8, 1.0),
    RunRecord("inferact", "sit_h0.45_s0", 1, 0.6, 0.5),
    RunRecord("inferact", "lie_h0.20_s0", 0, 0.7, 1.0),
    # inferact_posa has no finished run: its row is left out, not shown as zeros
]


def test_golden_outputs(tmp_path):
    paths = write_table(RECORDS, METHODS, tmp_path, title="Table 1 (golden)", paper=load_paper())
    assert [p.name for p in paths] == ["table1.md", "table1.csv", "table1.tex"]
    for p in paths:
        assert p.read_text() == (GOLDEN / p.name).read_text(), p.name


def test_numbers_and_columns():
    rows = aggregate(RECORDS, METHODS, load_paper())
    by = {r.method: r for r in rows}
    assert set(by) == {"summon", "summon_physics", "inferact"}
    assert by["summon"].tracking_score is None and by["summon"].success_rate == pytest.approx(0.5)
    assert by["summon_physics"].tracking_score == pytest.approx(0.5) and by["summon_physics"].n_runs == 3
    assert by["summon_physics"].tracking_score_std == pytest.approx((0.08 / 3) ** 0.5)
    assert by["inferact"].paper_success_rate == pytest.approx(0.84) and by["summon"].paper_tracking_score is None
    per_motion = aggregate(RECORDS, METHODS, per_motion=True)
    sit = next(r for r in per_motion if r.method == "inferact" and r.motion == "sit_h0.45_s0")
    assert sit.success_rate == pytest.approx(0.75) and sit.n_runs == 2
    text = (GOLDEN / "table1.csv").read_text()
    rows_csv = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows_csv[0]) == CSV_COLUMNS
    assert rows_csv[0]["tracking_score"] == "" and rows_csv[0]["paper_success_rate"] == "0.5300"


def test_records_from_each_summary_kind():
    assert record_from_summary("summon", "summon", "m", 0, {"success": True, "non_collision": 0.9}).success == 1.0
    rec = record_from_summary("inferact", "layout", "b", 2, {"records": [{"motion": "a", "tracking_score": 0.1, "success": 0.0},
                                                                         {"motion": "b", "tracking_score": 0.4, "success": 1.0}]})
    assert (rec.tracking_score, rec.success, rec.seed) == (0.4, 1.0, 2)
    rec = record_from_summary("summon_physics", "summon_physics", "m", 0, {"tracking_score": 0.3, "success": 0.5})
    assert (rec.tracking_score, rec.success) == (0.3, 0.5)


def test_no_records_is_a_user_error(tmp_path):
    with pytest.raises(InferactError, match="no finished runs"):
        write_table([], METHODS, tmp_path)


def test_ablation_curves_from_deterministic_eval_records(tmp_path):
    from inferact.harness.curves import format_csv, variant_curves, write_curves
    from inferact.harness.suites import expand_suite

    cells = expand_suite("ablation", "smoke", root=tmp_path, program=("inferact",))
    for i, cell in enumerate(cells[:2]):
        cell.run_dir.mkdir(parents=True)
        # window records (exploring policy, auto-resets) must not enter the curve; eval records do
        lines = [{"kind": "train", "iteration": 1}, {"kind": "window", "iteration": 3, "tracking_score": {cell.motion.name: 9.0}}] + [
            {"kind": "eval", "iteration": it, "tracking_score": {cell.motion.name: 0.1 * it + 0.05 * i}} for it in (2, 4, 6)]
        (cell.run_dir / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in lines) + "\n")
    curves = variant_curves(cells)
    assert list(curves) == ["full", "no_pose_prior", "plain_rl", "no_contact_gate", "prior_paper_eq5"]
    label, points = curves["no_pose_prior"]
    assert label == "no pose prior" and [p["iteration"] for p in points] == [2, 4, 6]
    assert points[0]["mean"] == pytest.approx(0.25) and points[0]["n"] == 1 and curves["plain_rl"][1] == []
    rows = format_csv(curves).splitlines()
    assert rows[0].startswith("variant,label,iteration,tracking_score_mean") and len(rows) == 1 + 6
    png, csv_path = write_curves(curves, tmp_path / "results")
    assert png.read_bytes()[:4] == b"\x89PNG" and csv_path.read_text() == format_csv(curves)
    with pytest.raises(InferactError, match="no layout run"):
        write_curves(variant_curves(cells[2:]), tmp_path / "empty")


def test_summon_capsule_row_and_placement_errors(tmp_path):
    from inferact.harness.suites import expand_suite
    from inferact.harness.table import SUMMON_CAPSULES, collect_records, format_markdown

    cell = expand_suite("table1", "smoke", root=tmp_path, program=("inferact",))[0]
    assert cell.method.kind == "summon"
    cell.run_dir.mkdir(parents=True)
    summon = {"success": True, "non_collision": 0.9, "non_collision_capsules": 0.8,
              "placement_error": [{"gt": 0, "position_error": 0.3}]}
    cell.summary_path.write_text(json.dumps(summon))
    records, missing = collect_records([cell])
    by = {r.method: r for r in records}
    assert by["summon"].success == 1.0 and by[SUMMON_CAPSULES[0]].success == 0.0 and not missing
    assert by["summon"].placement_error == pytest.approx(0.3)
    rows = aggregate(records, [("summon", "SUMMON"), SUMMON_CAPSULES])
    text = format_markdown(rows, aggregate(records, [("summon", "SUMMON"), SUMMON_CAPSULES], per_motion=True), "t")
    assert "Placement error (m)" in text and "| 0.30 |" in text and "'scored on capsules'" in text


def test_capsule_row_is_named_for_a_reader():
    """Issue 29: the smoke table had a row 'SUMMON, capsule-surface score (before issue 14)', internal wording."""
    from inferact.harness.table import SUMMON_CAPSULES

    label = SUMMON_CAPSULES[1]
    assert label == "SUMMON (scored on capsules)" and "issue" not in label.lower() and "before" not in label.lower()


def test_placement_error_is_in_the_csv_and_tex_too(tmp_path):
    """Issue 29: placement error was in table1.md but not in table1.csv or table1.tex."""
    records = [RunRecord("summon", "sit_h0.45_s0", 0, None, 1.0, 0.3), RunRecord("inferact", "sit_h0.45_s0", 0, 0.8, 1.0, 0.1),
               RunRecord("inferact", "sit_h0.45_s0", 1, 0.6, 0.0, 0.2)]
    md, table, tex = write_table(records, METHODS, tmp_path, paper={})
    rows = {r["method"]: r for r in csv.DictReader(io.StringIO(table.read_text()))}
    assert rows["summon"]["placement_error_m"] == "0.3000" and rows["inferact"]["placement_error_m"] == "0.1500"
    text = tex.read_text()
    assert "Placement error (m)" in text and r"\begin{tabular}{lccccc" in text
    assert "Ours & $0.700 \\pm 0.100$ & $0.500 \\pm 0.500$ & -- & -- & 0.15 & 2" in text
    assert "Ours (sit\\_h0.45\\_s0) & $0.700 \\pm 0.100$ & $0.500 \\pm 0.500$ & & & 0.15 & 2" in text
    assert "| Ours | 0.700 ± 0.100 | 0.500 ± 0.500 | — | — | 0.15 | 2 |" in md.read_text()


def test_ablation_figure_title_fits_every_line_shows_and_ticks_are_whole():
    """Issue 29: the title ran off both ends, 'full' hid under 'no contact gate' (0.02842 vs 0.02844), and two
    curve points gave ticks at 2.5, 3.5."""
    from inferact.harness.curves import curves_figure

    def points(*values):
        return [{"iteration": it, "mean": v, "std": 0.0, "min": v, "max": v, "n": 1} for it, v in zip((2, 4), values)]

    curves = {"full": ("full", points(0.02842, 0.0300)), "no_pose_prior": ("no pose prior", points(0.025, 0.027)),
              "plain_rl": ("plain RL", points(0.021, 0.024)), "no_contact_gate": ("no contact gate", points(0.02844, 0.0300)),
              "prior_paper_eq5": ("prior as Eq. 5", points(0.019, 0.022))}
    fig = curves_figure(curves, title="Ablation (smoke, procedural motions (NOT the paper's SAMP clips))")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    box = ax.title.get_window_extent(renderer)
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height  # the whole title is inside
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert len(lines) == 5
    styles = {(str(line.get_linestyle()), line.get_marker()) for line in lines.values()}
    assert len(styles) == 5  # each variant drawn its own way: coinciding curves both show
    full, gate = lines["full"], lines["no contact gate"]
    assert full.get_markersize() != gate.get_markersize() and gate.get_zorder() > full.get_zorder()
    assert [float(t) for t in ax.get_xticks() if 2 <= t <= 4] == [2.0, 3.0, 4.0]


def test_failed_runs_are_in_the_table_not_dropped(tmp_path):
    from inferact.harness.suites import expand_suite
    from inferact.harness.table import collect_records

    cells = expand_suite("table1", "smoke", root=tmp_path, program=("inferact",))
    by = {c.method.name: c for c in cells}
    by["inferact"].run_dir.mkdir(parents=True)
    by["inferact"].summary_path.write_text(json.dumps({"tracking_score": 0.4, "success": 1.0}))
    records, missing = collect_records(cells)
    assert [c.method.name for c in missing] == ["summon", "summon_physics", "inferact_posa"]
    md, table, tex = write_table(records, METHODS[:1] + [("summon_capsules", "capsules")] + METHODS[1:], tmp_path / "out",
                                 paper={}, failed=missing)
    rows = {r["method"]: r for r in csv.DictReader(io.StringIO(table.read_text()))}
    # every method is a row: the failed ones with no numbers and their failures counted, the finished one as before
    assert list(rows) == ["summon", "summon_capsules", "summon_physics", "inferact_posa", "inferact"]
    assert rows["inferact_posa"]["n_runs"] == "0" and rows["inferact_posa"]["n_failed"] == "1" and rows["inferact_posa"]["success_rate"] == ""
    assert rows["inferact"]["n_failed"] == "0" and rows["inferact"]["tracking_score"] == "0.4000"
    text = md.read_text()
    assert "| Ours w/ POSA | — | — | — | — | 0 + 1 failed |" in text and "## Failed runs" in text
    assert f"- `{by['summon_physics'].name}`" in text and "0 + 1 failed" in tex.read_text()
    with pytest.raises(InferactError, match="no finished runs"):
        write_table([], METHODS, tmp_path / "none", failed=[])


def test_a_failed_ablation_run_is_named_in_its_variants_label(tmp_path):
    from inferact.harness.curves import variant_curves
    from inferact.harness.suites import expand_suite

    cells = expand_suite("ablation", "smoke", root=tmp_path, program=("inferact",))
    curves = variant_curves(cells, failed=[cells[0]])
    assert curves["full"][0] == "full (1 run failed)" and curves["plain_rl"][0] == "plain RL"


def test_a_variants_mean_past_its_shortest_run_is_drawn_faded_not_joined():
    """Two cells of one variant, one stopped at iteration 4 and one going on to 8: the solid mean ends at 4 (both
    runs), the mean of the one still going is a faded tail from 4 on, and the legend names it once."""
    from inferact.harness.curves import combine, curves_figure

    full = combine([{2: 0.1, 4: 0.2}, {2: 0.3, 4: 0.4, 6: 0.6, 8: 0.7}])
    plain = combine([{2: 0.05, 4: 0.05, 6: 0.05}, {2: 0.02, 4: 0.03}])
    fig = curves_figure({"full": ("full", full), "plain_rl": ("plain RL", plain)})
    lines = fig.axes[0].get_lines()
    solid = {line.get_label(): line for line in lines if line.get_alpha() is None}
    faded = [line for line in lines if line.get_alpha() is not None]
    assert list(solid["full"].get_xdata()) == [2, 4] and list(solid["plain RL"].get_xdata()) == [2, 4]
    assert [list(line.get_xdata()) for line in faded] == [[4, 6, 8], [4, 6]]
    assert [line.get_ydata()[-1] for line in faded] == [0.7, 0.05]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend.count("faded: mean of the runs still going") == 1 and "full" in legend
