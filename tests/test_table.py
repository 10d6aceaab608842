"""Table 1 formatter: golden md / csv / tex on a fixed set of run summaries, and reading summaries per method."""

import csv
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
