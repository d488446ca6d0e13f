"""Reproduce the reference paper's statistics from its own tables and say where they disagree.

Tables 8 -> 9 (Plackett–Burman ANOVA) and 12 -> 13 (Box–Behnken ANOVA) are recomputed as printed;
the design checks and the repair search name the cell that makes each table consistent with the
printed ANOVA, and the consistent table is refitted. Then the text around them is checked: factor
labels against Table 7's ranges, held values, the ascent's start and steps, the relative errors of
Table 10, Eq. (8) against the fitted surface in actual units, the optimum and the level set of the
target angle.
"""
from __future__ import annotations

import re

import numpy as np
import pandas as pd

from doe.analyze import analyze_table
from doe.anova import fit_model, predict
from doe.ascent import check_held_values
from doe.elimination import backward_eliminate
from doe.inverse import invert
from doe.paper import (RESPONSE, ascent_runs, bbd_factors, bbd_middle_levels, bbd_runs, pb_factors, pb_runs,
                       printed_anova, printed_equation_8, text_claims)
from doe.published import compare_anova, parse_printed, read_printed_anova, source_name
from doe.report import json_safe, records, text_table
from doe.terms import quadratic_terms

REL_ERROR_TOLERANCE_PERCENT = 0.02
SOURCE = ("Huang, Zhang, Yi, Wan & Chen, 'Determination of intrinsic parameters and DEM parameter calibration "
          "of multi-component particles in millet threshing mixtures', Tables 7–13 and Eq. (8)")


def _apply(table: pd.DataFrame, changes) -> pd.DataFrame:
    out = table.copy()
    for row, col, _old, new in changes:
        out.loc[row, col] = new
    return out


def _anova_section(table, design, printed_number, factor_columns) -> dict:
    printed = printed_anova(printed_number)
    as_printed = analyze_table(table, design, RESPONSE, factor_columns, printed_anova=printed)
    section = {
        "design_findings": records(as_printed.findings),
        "as_printed": {
            "anova": records(as_printed.anova) if as_printed.anova is not None else None,
            "printed_cells": int(len(as_printed.comparison)),
            "printed_cells_reproduced": int(as_printed.comparison["agrees"].sum()),
            "disagreeing": records(as_printed.comparison[~as_printed.comparison["agrees"]]),
        },
        "consistent_edits": [{"kind": r.kind, "description": r.description,
                              "cells": [{"row": c[0], "column": c[1], "printed": c[2], "consistent": c[3]}
                                        for c in r.changes]}
                             for r in as_printed.repairs.itertuples()],
    }
    if len(as_printed.repairs) >= 1:
        fixed = _apply(table, as_printed.repairs.iloc[0]["changes"])
        a = analyze_table(fixed, design, RESPONSE, factor_columns, printed_anova=None)
        cmp = compare_anova(a.anova, read_printed_anova(printed, factor_columns))
        section["corrected"] = {
            "edit": as_printed.repairs.iloc[0]["description"],
            "design_findings": records(a.findings),
            "anova": records(a.anova),
            "statistics": records(a.statistics),
            "coefficients": records(a.coefficients),
            "printed_cells": int(len(cmp)),
            "printed_cells_reproduced": int(cmp["agrees"].sum()),
            "comparison": records(cmp),
        }
        if a.effects is not None:
            section["corrected"]["effects"] = records(a.effects)
        section["_fixed_table"] = fixed
    return section


def _label_checks(pb_fs, pb_names, claims) -> dict:
    """Do Tables 10/11's C, D, E mean Table 7's C, D, E? Compare level ranges and the text's names."""
    ranges = {f.name: (f.low, f.high) for f in pb_fs}
    asc = ascent_runs()
    bbd = {f.name: (f.low, f.high) for f in bbd_factors()}
    norm = lambda s: re.sub(r"\s+", " ", re.sub(r"\s*[-–]\s*", "-", s.lower().replace("45 steel plate", "steel")
                                                 .replace("45 steel", "steel"))).strip()
    text_names = claims["surface_factor_names"]["names"]
    by_name = {norm(v): k for k, v in pb_names.items()}
    rows = []
    for label in ("C", "D", "E"):
        lo10, hi10 = float(asc[label].min()), float(asc[label].max())
        lo11, hi11 = bbd[label]
        inside = lambda lo, hi, r: r[0] - 1e-12 <= lo and hi <= r[1] + 1e-12
        fits_range = [k for k, r in ranges.items() if inside(lo10, hi10, r) and inside(lo11, hi11, r)]
        named = by_name.get(norm(text_names[label]))
        rows.append({
            "label": label,
            "table7_meaning": pb_names[label], "table7_range": list(ranges[label]),
            "table10_range": [lo10, hi10], "table11_range": [lo11, hi11],
            "within_table7_range_of_same_label": inside(lo10, hi10, ranges[label]) and inside(lo11, hi11, ranges[label]),
            "table7_factors_whose_range_fits": fits_range,
            "text_name": text_names[label], "table7_factor_by_text_name": named,
        })
    return {"labels": rows,
            "mapping": {r["label"]: r["table7_factor_by_text_name"] for r in rows}}


def _relative_error_reference(asc: pd.DataFrame) -> dict:
    """The reference angle R that Table 10's relative errors imply, |theta - R| / R = delta, the rows
    that fit it and what the others would print at that R. A row fits within 0.02 % (the printed
    0.01 % plus rounding of the angle and of R in the authors' arithmetic)."""
    theta = asc[RESPONSE].to_numpy()
    delta = asc["Relative error δ /%"].to_numpy()
    grid = np.arange(20.0, 40.0, 1e-4)
    fits = np.abs(100 * np.abs(theta[None, :] - grid[:, None]) / grid[:, None] - delta[None, :]) <= REL_ERROR_TOLERANCE_PERCENT + 1e-9
    count = fits.sum(axis=1)
    best = count.max()
    # the widest contiguous run of R with the most rows fitting
    ok = grid[count == best]
    lo, hi = float(ok.min()), float(ok.max())
    mid = 0.5 * (lo + hi)
    rows = fits[np.argmin(np.abs(grid - mid))]
    out = {"tolerance_percent": REL_ERROR_TOLERANCE_PERCENT, "reference_low_deg": lo, "reference_high_deg": hi, "rows_fitting": int(best), "rows": len(theta),
           "outliers": []}
    for i in np.flatnonzero(~rows):
        out["outliers"].append({"row": int(asc.index[i]), "printed_percent": float(delta[i]),
                                "at_reference_percent": float(100 * abs(theta[i] - mid) / mid),
                                "angle_for_printed_percent": float(mid * (1 - delta[i] / 100) if theta[i] < mid
                                                                   else mid * (1 + delta[i] / 100))})
    return out


def _ascent_checks(pb_fs, claims, mapping) -> dict:
    asc = ascent_runs()
    cols = ["C", "D", "E"]
    steps = {c: float(np.round(np.diff(asc[c].to_numpy()).mean(), 12)) for c in cols}
    constant = {c: bool(np.allclose(np.diff(asc[c].to_numpy()), steps[c])) for c in cols}
    start_text = claims["ascent_start_and_steps"]["initial_values"]
    steps_text = claims["ascent_start_and_steps"]["step_sizes"]
    start_table = {c: float(asc[c].iloc[0]) for c in cols}
    start_mismatch = [c for c in cols if abs(start_text[c] - start_table[c]) > 1e-12]
    step_mismatch = [c for c in cols if abs(steps_text[c] - steps[c]) > 1e-12]
    target = claims["measured_angle"]["target_deg"]
    with_target = [100 * abs(t - target) / target for t in asc[RESPONSE]]
    ref = _relative_error_reference(asc)
    best = int(asc["Relative error δ /%"].idxmin())
    bbd = {f.name: f for f in bbd_factors()}
    region_ok = {c: bool(abs(bbd[c].centre - asc.loc[best, c]) < 1e-12 and abs(bbd[c].half_range - steps[c]) < 1e-12)
                 for c in cols}
    middle = bbd_middle_levels()
    pb = {f.name: f for f in pb_fs}
    held = claims["screening_not_significant"]["held_values"]
    held_findings = check_held_values(pb_fs, held)
    return {
        "steps_in_table": steps, "steps_constant": constant, "steps_in_text": steps_text,
        "step_mismatch": step_mismatch,
        "start_in_table": start_table, "start_in_text": start_text, "start_mismatch": start_mismatch,
        "relative_error_printed": asc["Relative error δ /%"].tolist(),
        "relative_error_against_target": with_target, "target_deg": target,
        "implied_reference": ref,
        "best_row": best,
        "table11_is_best_row_plus_minus_one_step": region_ok,
        "table11_middle_is_centre": {c: bool(abs(middle[c] - bbd[c].centre) < 1e-12) for c in cols},
        "held_values": held,
        "held_value_findings": [f.message for f in held_findings],
        "held_centres": {k: pb[k].centre for k in held},
        "moved_factors_in_table7_terms": mapping,
    }


def _eq8_checks(fixed_bbd: pd.DataFrame, claims) -> dict:
    fs = bbd_factors()
    names = [f.name for f in fs]
    fit = fit_model(fixed_bbd, RESPONSE, quadratic_terms(names), factors=fs, replicate_columns=names)
    fitted = fit.actual_coefficients.set_index("term")["coefficient"]
    eq = printed_equation_8()
    rows, eq_terms = [], []
    for term_text, coef_text in zip(eq["Term"], eq["Coefficient"]):
        term = "Intercept" if term_text == "Intercept" else source_name(term_text, names)
        eq_terms.append(term)
        p = parse_printed(coef_text)
        v = float(fitted.get(term, np.nan))
        rows.append({"term": term_text, "printed": coef_text, "fitted_full_model": v, "agrees": p.agrees(v)})
    missing = [{"term": t, "fitted_full_model": float(c)} for t, c in fitted.items() if t not in eq_terms]
    opt = claims["optimum"]["values"]
    point = pd.DataFrame([opt])
    eq_coef = pd.DataFrame({"term": eq_terms, "coefficient": [parse_printed(c).value for c in eq["Coefficient"]]})
    eq_value = float(predict(eq_coef, point)[0])
    full_value = float(predict(fit.actual_coefficients, point)[0])
    # the model with exactly Eq. (8)'s terms, refitted (what Eq. 8 should read)
    eq_model_terms = [t for t in eq_terms if t != "Intercept"]
    refit = fit_model(fixed_bbd, RESPONSE, eq_model_terms, factors=fs, replicate_columns=names)
    refit_value = float(predict(refit.actual_coefficients, point)[0])
    reduced, steps = backward_eliminate(fixed_bbd, RESPONSE, quadratic_terms(names), 0.05, factors=fs,
                                        replicate_columns=names)
    coded_opt = {f.name: float(np.round(f.to_coded(opt[f.name]), 9)) for f in fs}
    design_rows = [int(i) for i, r in fixed_bbd.iterrows()
                   if all(abs(r[n] - coded_opt[n]) < 1e-9 for n in names)]
    dd = float(fit.coefficients.set_index("term").loc["D:E", "coefficient"])
    return {
        "interaction_naming": (f"Table 13 prints ED and Eq. (8) DE: the same term (D:E); its coded coefficient "
                               f"{dd:+.4g} gives {float(fitted['D:E']):+.6g} in actual units, the printed sign"),
        "coefficients": rows,
        "all_printed_terms_match_full_model": bool(all(r["agrees"] for r in rows)),
        "terms_missing_from_eq8": missing,
        "prediction_at_optimum": {"point": opt, "eq8_as_printed": eq_value, "full_model": full_value,
                                  "eq8_terms_refitted": refit_value,
                                  "printed": claims["optimum"]["predicted_deg"]},
        "eq8_terms_refitted_actual": records(refit.actual_coefficients),
        "eq8_terms_refitted_p": records(refit.anova[["source", "p"]]),
        "backward_elimination_alpha_0.05": {"removed": records(steps),
                                             "kept": reduced.term_names,
                                             "actual_coefficients": records(reduced.actual_coefficients)},
        "eq8_terms": eq_model_terms,
        "optimum_coded": coded_opt,
        "optimum_is_design_run": design_rows,
        "_fit": fit,
    }


def _optimum(fit, claims) -> dict:
    target = claims["measured_angle"]["target_deg"]
    fs = bbd_factors()
    inv = invert(fit.coefficients, fs, target)
    opt = claims["optimum"]["values"]
    paper_pred = float(predict(fit.actual_coefficients, pd.DataFrame([opt]))[0])
    return {"target_deg": target, "model": "full quadratic of Table 12 (corrected)",
            "level_set_points": int(len(inv.level_set)), "extent": records(inv.extent),
            "nearest_centre": json_safe(inv.chosen.drop(columns=["rule"]).iloc[0].to_dict()),
            "paper_point": opt, "paper_point_predicted_deg": paper_pred,
            "paper_point_off_target_deg": paper_pred - target}


def reproduce_paper() -> dict:
    """The full reproduction as a JSON-safe dict; `anomalies` lists what disagrees, one line each."""
    claims = text_claims()
    pb_fs, pb_names = pb_factors()
    pb = _anova_section(pb_runs(), "pb", 9, list("ABCDEF"))
    bbd = _anova_section(bbd_runs(), "bbd", 13, ["C", "D", "E"])
    labels = _label_checks(pb_fs, pb_names, claims)
    asc = _ascent_checks(pb_fs, claims, labels["mapping"])
    eq8 = _eq8_checks(bbd.pop("_fixed_table"), claims)
    fit = eq8.pop("_fit")
    pb.pop("_fixed_table", None)
    opt = _optimum(fit, claims)
    ranking = [r["term"] for r in pb["corrected"]["effects"]] if "corrected" in pb else []
    report = {"source": SOURCE, "table8_vs_table9": pb, "table12_vs_table13": bbd, "factor_labels": labels,
              "steepest_ascent": asc, "equation_8": eq8, "optimum": opt,
              "pb_effect_ranking": {"computed": ranking, "text": ["D", "E", "C", "B", "F", "A"]}}
    report["anomalies"] = _anomalies(report)
    return json_safe(report)


def _anomalies(r: dict) -> list[str]:
    out = []
    for key, table, anova in (("table8_vs_table9", "Table 8", "Table 9"), ("table12_vs_table13", "Table 12", "Table 13")):
        s = r[key]
        ap = s["as_printed"]
        line = (f"{table} as printed reproduces {ap['printed_cells_reproduced']} of {ap['printed_cells']} numbers of "
                f"{anova}; design checks: " + "; ".join(f["message"] for f in s["design_findings"]
                                                          if f["check"] in ("orthogonality", "duplicate", "balance")))
        out.append(line)
        if "corrected" in s:
            c = s["corrected"]
            single = [e for e in s["consistent_edits"] if e["kind"] != "swap"]
            note = "" if single else " (no single design or response cell does: the responses are consistent)"
            out.append(f"{table}: the edit '{c['edit']}' restores the standard design and reproduces "
                       f"{c['printed_cells_reproduced']} of {c['printed_cells']} printed numbers of {anova}{note}")
    for row in r["factor_labels"]["labels"]:
        if not row["within_table7_range_of_same_label"]:
            out.append(f"Tables 10–13 label {row['label']}: its levels ({row['table10_range'][0]:g}–{row['table10_range'][1]:g}) "
                       f"lie outside Table 7's {row['label']} ({row['table7_meaning']}, {row['table7_range'][0]:g}–"
                       f"{row['table7_range'][1]:g}); the text calls it the {row['text_name']}, Table 7's "
                       f"{row['table7_factor_by_text_name']}")
    m = r["factor_labels"]["mapping"]
    pb_sig = [e["term"] for e in r["table8_vs_table9"].get("corrected", {}).get("effects", []) if e["significant"]]
    moved = list(m.values())
    if set(moved) != set(pb_sig):
        out.append(f"the screening's significant factors are {', '.join(sorted(pb_sig))} (Table 7 letters), but the ascent "
                   f"moves Table 7's {', '.join(moved)}: {', '.join(sorted(set(pb_sig) - set(moved)))} is dropped and "
                   f"{', '.join(sorted(set(moved) - set(pb_sig)))} (not significant) is moved")
    a = r["steepest_ascent"]
    out += a["held_value_findings"]
    for c in a["start_mismatch"]:
        out.append(f"the text starts the ascent's {c} at {a['start_in_text'][c]:g}; Table 10 row 1 has "
                   f"{a['start_in_table'][c]:g}")
    for c in a["step_mismatch"]:
        out.append(f"the text's step for {c} is {a['steps_in_text'][c]:g}; Table 10 steps by {a['steps_in_table'][c]:g}")
    ref = a["implied_reference"]
    if not ref["reference_low_deg"] <= a["target_deg"] <= ref["reference_high_deg"]:
        out.append(f"Table 10's relative errors imply a reference angle of {ref['reference_low_deg']:.3f}–"
                   f"{ref['reference_high_deg']:.3f}° ({ref['rows_fitting']} of {ref['rows']} rows), not the measured "
                   f"{a['target_deg']:g}° (against which they would be "
                   + ", ".join(f"{v:.2f}" for v in a["relative_error_against_target"]) + " %)")
        for o in ref["outliers"]:
            out.append(f"Table 10 row {o['row']}: {o['printed_percent']:g} % fits no such reference with the other rows (within {ref['tolerance_percent']:g} %); "
                       f"at {0.5 * (ref['reference_low_deg'] + ref['reference_high_deg']):.3f}° it would be "
                       f"{o['at_reference_percent']:.2f} % (or the angle {o['angle_for_printed_percent']:.2f}°)")
    e = r["equation_8"]
    for t in e["terms_missing_from_eq8"]:
        out.append(f"Eq. (8) omits the {t['term']} term ({t['fitted_full_model']:g} in actual units) although its linear "
                   f"terms and intercept are the full model's; as printed it gives {e['prediction_at_optimum']['eq8_as_printed']:.4f}° "
                   f"at the optimum, the full model {e['prediction_at_optimum']['full_model']:.4f}° (the printed "
                   f"{e['prediction_at_optimum']['printed']:g}°)")
    kept = e["backward_elimination_alpha_0.05"]["kept"]
    if sorted(kept) != sorted(e["eq8_terms"]):
        out.append(f"'after eliminating non-significant factors' Eq. (8) keeps {', '.join(e['eq8_terms'])}; hierarchical "
                   f"backward elimination at alpha 0.05 keeps {', '.join(kept)}")
    o = r["optimum"]
    coded = "(" + ", ".join(f"{k} {v:+.0f}" for k, v in e["optimum_coded"].items()) + ")"
    if abs(o["paper_point_off_target_deg"]) > 0.005:
        out.append(f"the chosen optimum {o['paper_point']} is Box–Behnken run {e['optimum_is_design_run']} "
                   f"(coded {coded}); the model predicts {o['paper_point_predicted_deg']:.4f}° there, "
                   f"{o['paper_point_off_target_deg']:+.4f}° from the {o['target_deg']:g}° target; the target's level set "
                   "spans " + ", ".join(f"{x['factor']} {x['actual_min']:.4g}–{x['actual_max']:.4g}" for x in o["extent"]))
    return out


def format_reproduction(r: dict) -> str:
    lines = [f"Reproduction of {r['source']}", ""]
    for key, title in (("table8_vs_table9", "Table 8 -> Table 9 (Plackett–Burman)"),
                       ("table12_vs_table13", "Table 12 -> Table 13 (Box–Behnken)")):
        s = r[key]
        lines += [title, "  design checks of the printed table:"]
        lines += [f"    [{f['check']}] {f['message']}" for f in s["design_findings"]] or ["    none"]
        ap = s["as_printed"]
        lines.append(f"  as printed: {ap['printed_cells_reproduced']} of {ap['printed_cells']} printed ANOVA numbers reproduced")
        lines += [f"  consistent edit: {e['description']} ({e['kind']})" for e in s["consistent_edits"]]
        if "corrected" in s:
            c = s["corrected"]
            lines.append(f"  corrected table: {c['printed_cells_reproduced']} of {c['printed_cells']} printed numbers "
                         f"reproduced; design checks: {len(c['design_findings'])} finding(s)")
            cmp = pd.DataFrame(c["comparison"])
            lines.append("  recomputed ANOVA of the corrected table (printed -> computed):")
            for src, grp in cmp.groupby("source", sort=False):
                lines.append("    " + f"{src:<12}" + "  ".join(f"{q}: {p} -> {v:.4g}" for q, p, v in
                                                              zip(grp["quantity"], grp["printed"], grp["computed"])))
        lines.append("")
    e = r["equation_8"]
    lines.append("Eq. (8) against the fitted full quadratic in actual units:")
    lines.append("  " + e["interaction_naming"])
    for c in e["coefficients"]:
        lines.append(f"  {c['term']:<10} printed {c['printed']:>11}  fitted {c['fitted_full_model']:>14.10g}  "
                     f"{'ok' if c['agrees'] else 'DIFFERS'}")
    for t in e["terms_missing_from_eq8"]:
        lines.append(f"  {t['term']:<10} not printed          fitted {t['fitted_full_model']:>14.10g}")
    p = e["prediction_at_optimum"]
    lines.append("  Eq. (8)'s terms refitted (what it should print): " + " ".join(
        f"{c['coefficient']:+.8g}" + ("" if c["term"] == "Intercept" else "·" + c["term"].replace(":", ""))
        for c in e["eq8_terms_refitted_actual"]))
    lines.append(f"  at {p['point']}: Eq. (8) as printed {p['eq8_as_printed']:.4f}°, full model {p['full_model']:.4f}°, "
                 f"Eq. (8)'s terms refitted {p['eq8_terms_refitted']:.4f}°, printed {p['printed']}°")
    o = r["optimum"]
    lines += ["", f"Level set of {o['target_deg']}° ({o['level_set_points']} points) — the calibration's non-uniqueness:",
              text_table(pd.DataFrame(o["extent"])),
              "  nearest the centre: " + ", ".join(f"{k}={v:.4g}" for k, v in o["nearest_centre"].items()
                                                  if not k.endswith("_coded")),
              "", f"Plackett–Burman effect ranking: computed {', '.join(r['pb_effect_ranking']['computed'])}; "
                  f"text {', '.join(r['pb_effect_ranking']['text'])}", "", "Anomalies:"]
    lines += [f"  - {a}" for a in r["anomalies"]]
    return "\n".join(lines)
