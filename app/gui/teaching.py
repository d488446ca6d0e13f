"""Teaching mode: what each calibration stage does and why, told with the paper's own numbers
(taken from doe.reproduce's report, never typed in here), so a class can step through the
calibration without waiting for a simulation."""
from __future__ import annotations

from app.gui.calibration import STAGE_KEYS


def _effects_line(report: dict) -> str:
    eff = report["table8_vs_table9"].get("corrected", {}).get("effects", [])
    if not eff:
        return ""
    sig = [e for e in eff if e["significant"]]
    parts = ", ".join(f"{e['term']} (t = {e['t']:+.2f})" for e in sig)
    limit = eff[0]["t_limit"]
    return f"With the corrected table, the effects beyond the t limit {limit:.2f} are {parts}."


def explanations(report: dict, measured_deg: float | None) -> dict[str, str]:
    """Markdown per stage key."""
    pb = report["table8_vs_table9"]
    bb = report["table12_vs_table13"]
    asc = report["steepest_ascent"]
    opt = report["optimum"]
    eq8 = report["equation_8"]
    target = opt["target_deg"] if measured_deg is None else measured_deg
    edit_pb = pb["consistent_edits"][0]["description"] if pb["consistent_edits"] else "none"
    edit_bb = bb["consistent_edits"][0]["description"] if bb["consistent_edits"] else "none"
    stats = {s["statistic"]: s["value"] for s in bb.get("corrected", {}).get("statistics", [])}
    held = ", ".join(f"{k} = {v:g}" for k, v in asc["held_values"].items())
    steps = ", ".join(f"{k} by {v:g}" for k, v in asc["steps_in_table"].items())
    ext = "; ".join(f"{x['factor']} {x['actual_min']:.3g}–{x['actual_max']:.3g}" for x in opt["extent"])
    nc = opt["nearest_centre"]
    texts = {
        "screening": (
            "**What:** six contact parameters (Table 7, A–F) could matter for the angle of repose. A "
            "Plackett–Burman design tests all six in only 12 runs, each factor at a low and a high level, "
            "so that every main effect is estimated independently of the others.\n\n"
            "**Why:** simulations are expensive: screening finds the few parameters worth calibrating; the "
            "rest are held at a fixed value.\n\n"
            f"**In the paper:** Table 8 lists the 12 runs. Recomputing Table 9 from Table 8 as printed reproduces "
            f"{pb['as_printed']['printed_cells_reproduced']} of {pb['as_printed']['printed_cells']} numbers; the "
            f"edit '{edit_pb}' makes the design standard again and reproduces all "
            f"{pb['corrected']['printed_cells_reproduced']}. {_effects_line(report)} The Pareto chart ranks the "
            "effects by their t value: bars past the red line are significant."),
        "ascent": (
            "**What:** starting from one corner of the screened range, the significant parameters are moved "
            "together in steps in the direction that brings the simulated angle toward the measured one "
            "(steepest ascent or descent of the first-order model).\n\n"
            "**Why:** the screening's ranges may not contain the answer; the path finds the neighbourhood of "
            "the target cheaply before a detailed model is fitted there.\n\n"
            f"**In the paper:** Table 10 steps {steps}, holding {held}. Row {asc['best_row']} comes closest "
            f"to the target {target:g}°, so the response surface is fitted over that row ± one step (Table 11). "
            + " ".join(asc["held_value_findings"])),
        "surface": (
            "**What:** a Box–Behnken design places runs at the middle of the edges of the cube spanned by "
            "the region plus centre replicates, enough to fit a full quadratic model with interactions and "
            "curvature. ANOVA tells which terms the data support.\n\n"
            "**Why:** near the target the response is curved; a quadratic surface can be solved for the "
            "parameters that give the measured angle.\n\n"
            f"**In the paper:** Table 12's 17 runs. The edit '{edit_bb}' makes Table 13 reproducible "
            f"({bb['corrected']['printed_cells_reproduced']} of {bb['corrected']['printed_cells']} numbers); "
            f"R² = {stats.get('r_squared', float('nan')):.4f}. {eq8['interaction_naming']}. The contour shows "
            "the fitted angle over two factors with the third held; the red curve is the measured angle."),
        "optimum": (
            "**What:** solve the fitted surface for the measured angle: every parameter combination on the "
            "red level set gives the target, so one point is chosen by a stated rule.\n\n"
            "**Why:** one measured angle cannot pin down three parameters: the level set's extent shows how "
            "non-unique the calibration is.\n\n"
            f"**In the paper:** the level set of {opt['target_deg']:g}° spans {ext}. The point nearest the "
            f"centre is C = {nc['C']:.4g}, D = {nc['D']:.4g}, E = {nc['E']:.4g}. The paper's chosen optimum "
            f"{opt['paper_point']} predicts {opt['paper_point_predicted_deg']:.3f}° on the full model, "
            f"{opt['paper_point_off_target_deg']:+.3f}° off the target."),
        "verification": (
            "**What:** simulate again at the chosen parameters with new random seeds and compare the mean "
            "angle (± 2 sd) with the measurement.\n\n"
            "**Why:** the surface is a model of the simulation; only a new simulation shows that the chosen "
            "parameters reproduce the measured angle.\n\n"
            "**In the paper:** the table compares the measured angle with the paper's simulation at its "
            "calibrated parameters."),
    }
    missing = set(STAGE_KEYS) - set(texts)
    if missing:
        raise ValueError(f"teaching texts missing for stages {sorted(missing)}")
    return texts
