"""The millet paper reproduced from its own tables: published numbers where they are consistent,
the detected anomalies where they are not."""
import json

import pytest

from app import cli
from doe.reproduce import format_reproduction, reproduce_paper


@pytest.fixture(scope="module")
def report():
    return reproduce_paper()


def test_table8_rows_9_and_10_have_D_swapped_and_then_reproduce_table9(report):
    s = report["table8_vs_table9"]
    checks = {(f["check"], f["column"]) for f in s["design_findings"]}
    assert ("orthogonality", "A,D") in checks
    assert {f["row"] for f in s["design_findings"] if f["check"] == "extra"} == {9, 10}
    assert s["as_printed"]["printed_cells_reproduced"] < s["as_printed"]["printed_cells"]
    # the only edit that reconciles Table 8 with Table 9: D of rows 9 and 10 exchanged
    assert [e["description"] for e in s["consistent_edits"]] == ["row 9, D: +1 -> -1; row 10, D: -1 -> +1"]
    c = s["corrected"]
    assert c["design_findings"] == []
    assert c["printed_cells_reproduced"] == c["printed_cells"] == 35
    anova = {r["source"]: r for r in c["anova"]}
    assert round(anova["Model"]["sum_sq"], 2) == 185.89
    assert round(anova["D"]["sum_sq"], 2) == 117.00
    assert round(anova["A"]["sum_sq"], 4) == 0.0884
    assert round(anova["Model"]["F"], 2) == 18.56 and round(anova["Model"]["p"], 4) == 0.0028
    # as printed the A and D sums of squares are far off (non-orthogonal columns)
    printed = {r["source"]: r for r in s["as_printed"]["anova"]}
    assert round(printed["D"]["sum_sq"], 2) == 60.45 and round(printed["A"]["sum_sq"], 2) == 8.25


def test_table12_run5_must_be_0_m1_m1_and_then_reproduces_table13(report):
    s = report["table12_vs_table13"]
    msgs = [f["message"] for f in s["design_findings"]]
    assert any("rows 5, 6 are the same run (0, -1, +1)" in m for m in msgs)
    assert any("standard point (0, -1, -1) is missing" in m for m in msgs)
    assert [e["description"] for e in s["consistent_edits"]] == ["row 5, E: +1 -> -1"]
    c = s["corrected"]
    assert c["printed_cells_reproduced"] == c["printed_cells"] == 63
    a = {r["source"]: r for r in c["anova"]}
    assert round(a["Model"]["sum_sq"], 2) == 58.69 and round(a["D:E"]["sum_sq"], 4) == 0.4096
    assert round(a["Lack of Fit"]["p"], 4) == 0.2268 and round(a["Residual"]["mean_sq"], 4) == 0.1703
    stats = {r["statistic"]: r["value"] for r in c["statistics"]}
    assert stats["r_squared"] == pytest.approx(0.9801, abs=5e-5)


def test_surface_labels_are_table7s_B_E_C(report):
    labels = report["factor_labels"]
    assert labels["mapping"] == {"C": "B", "D": "E", "E": "C"}
    assert not any(r["within_table7_range_of_same_label"] for r in labels["labels"])
    assert any("D is dropped and B (not significant) is moved" in a for a in report["anomalies"])


def test_text_claims_held_values_and_ascent_start(report):
    a = report["steepest_ascent"]
    assert a["held_value_findings"] == ["B is held at 0.55, outside its screened range 0.01 to 0.09; the centre would be 0.05"]
    assert a["start_mismatch"] == ["E"] and a["start_in_table"]["E"] == 0.35
    assert a["step_mismatch"] == []
    assert a["best_row"] == 3 and all(a["table11_is_best_row_plus_minus_one_step"].values())
    ref = a["implied_reference"]
    assert 27.85 < ref["reference_low_deg"] <= ref["reference_high_deg"] < 27.87  # not the measured 27.34
    assert [o["row"] for o in ref["outliers"]] == [1]


def test_equation_8_is_the_full_model_without_its_CE_term(report):
    e = report["equation_8"]
    assert e["all_printed_terms_match_full_model"]
    assert e["terms_missing_from_eq8"] == [{"term": "C:E", "fitted_full_model": pytest.approx(-412.5)}]
    p = e["prediction_at_optimum"]
    assert p["full_model"] == pytest.approx(27.5625, abs=1e-9) == p["printed"]
    assert p["eq8_terms_refitted"] == pytest.approx(27.5625, abs=1e-9)
    assert p["eq8_as_printed"] == pytest.approx(32.3888, abs=1e-4)
    assert e["backward_elimination_alpha_0.05"]["kept"] == ["C", "D", "E", "C:D", "C^2", "D^2"]
    assert e["optimum_is_design_run"] == [11]


def test_the_target_angle_has_a_level_set_not_a_point(report):
    o = report["optimum"]
    assert o["nearest_centre"]["predicted"] == pytest.approx(27.34, abs=1e-8)
    ext = {r["factor"]: r for r in o["extent"]}
    assert ext["C"]["share_of_range"] == pytest.approx(1.0) and ext["D"]["share_of_range"] == pytest.approx(1.0)
    assert ext["E"]["actual_max"] == pytest.approx(0.4037, abs=2e-4)
    assert o["paper_point_off_target_deg"] == pytest.approx(0.2225, abs=1e-9)
    assert report["pb_effect_ranking"]["computed"] == report["pb_effect_ranking"]["text"]


def test_cli_reproduce_paper_and_doe_analyze(capsys):
    assert cli.main(["reproduce-paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["anomalies"]) >= 10
    assert cli.main(["doe", "analyze", "assets/paper/table12_bbd_runs.csv", "--design", "bbd", "--response", "angle",
                     "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert any(f["check"] == "duplicate" and f["row"] == 6 for f in a["findings"])
    assert {r["source"] for r in a["anova"]} >= {"Model", "C:D", "Lack of Fit", "Pure Error", "Cor Total"}
    assert cli.main(["doe", "analyze", "assets/paper/table08_pb_runs.csv", "--design", "pb"]) == 2  # no --response


def test_text_report_names_the_suspect_cells(report):
    text = format_reproduction(report)
    assert "row 5, E: +1 -> -1" in text and "row 9, D: +1 -> -1; row 10, D: -1 -> +1" in text
