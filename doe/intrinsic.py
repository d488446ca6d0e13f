"""Intrinsic parameters from lab readings: the reference paper's Eqs. (1)-(7), with mean, SD and SE.

Huang, Zhang, Yi, Wan & Chen, "Determination of intrinsic parameters and DEM parameter
calibration of multi-component particles in millet threshing mixtures" (Materials and Methods):

  (1) Poisson's ratio      nu = |((A1 - A2)/A1) / ((B1 - B2)/B1)|
                           A: transverse diameter before/after compression, B: axial length.
  (2) elastic modulus      E1 = (F1/A3) / eps   (F1 in N, A3 in mm^2 -> MPa; eps the axial strain)
  (3) shear modulus        G = E1 / (2 (1 + nu))
  (4) static friction      f1 = tan(alpha1)     (alpha1: critical sliding angle of the incline)
  (5) rolling friction     f2 = r tan(alpha2)   (alpha2: critical rolling angle)
  (6) restitution          e = (Vp1 - Vp2) / (Vp3 - Vp4)   (air-blown collision on a track)
  (7) restitution          e = sqrt(h / H)      (drop on the steel plate: rebound h, drop H)

How two of them are read here:

* Eq. (5). The paper calls r "the radius of gyration of the sphere, mm". With r in mm, r tan(alpha2)
  is a length: the classical rolling-resistance lever arm delta (rolling torque = delta F_n). The
  coefficient the paper calibrates (Tables 3 and 7, 0.01-0.09) and EDEM's / this engine's rolling
  friction is dimensionless: torque = mu_r F_n R with R the rolling radius (centre to contact
  point), and a ball held by that torque starts to roll when mg sin(alpha) R = mu_r mg cos(alpha) R,
  i.e. mu_r = tan(alpha2) = delta / R. So r is read as the rolling radius (the "radius of gyration"
  is taken as a mistranslation: a sphere's true radius of gyration sqrt(2/5) R plays no part in the
  rolling-start balance). Reported: rolling_friction = tan(alpha2) (dimensionless, what the engine
  takes), and, where r is given, Eq. (5) as printed, rolling_lever_arm_mm = r tan(alpha2).
* Eq. (6). With velocities signed along the track (one positive direction), separation and
  approach have opposite signs, so the printed ratio is -e. reposelab returns
  e = -(Vp1 - Vp2)/(Vp3 - Vp4) = (Vp2 - Vp1)/(Vp3 - Vp4) and refuses a reading where the bodies would
  still approach after the collision (e < 0): that means the velocities were entered as speeds.

SD is the sample standard deviation (n - 1 in the denominator): it is the one Table 1 prints
(0.0082 for ten readings of 0.37/0.38/0.39; the population SD would print 0.0077), and
SE = SD / sqrt(n).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

TESTS = ("poisson", "modulus", "incline", "rolling", "collision", "drop")
# raw columns each test needs (units in the docstring); optional columns in brackets below
REQUIRED = {
    "poisson": ("A1", "A2", "B1", "B2"),
    "modulus": ("F1", "A3"),          # plus strain, or B1 and B2
    "incline": ("alpha1",),
    "rolling": ("alpha2",),           # r optional
    "collision": ("Vp1", "Vp2", "Vp3", "Vp4"),
    "drop": ("H", "h"),
}
QUANTITY = {"poisson": "poisson_ratio", "modulus": "elastic_modulus_mpa", "incline": "static_friction",
            "rolling": "rolling_friction", "collision": "restitution", "drop": "restitution"}


# --------------------------------------------------------------------------------------------
# the equations
# --------------------------------------------------------------------------------------------
def _arr(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: every reading must be a finite number")
    return a


def poisson_ratio(a1, a2, b1, b2) -> np.ndarray:
    """Eq. (1): |((A1 - A2)/A1) / ((B1 - B2)/B1)|; A diameter, B length, before/after (same units)."""
    a1, a2, b1, b2 = (_arr(v, n) for v, n in ((a1, "A1"), (a2, "A2"), (b1, "B1"), (b2, "B2")))
    if np.any(a1 <= 0) or np.any(b1 <= 0):
        raise ValueError("A1 and B1 (dimensions before compression) must be > 0")
    axial = (b1 - b2) / b1
    if np.any(axial == 0):
        raise ValueError("a reading with B1 == B2 has no axial strain: Poisson's ratio is undefined there")
    return np.abs(((a1 - a2) / a1) / axial)


def elastic_modulus_mpa(f1_n, a3_mm2, strain) -> np.ndarray:
    """Eq. (2): E1 = (F1/A3)/eps in MPa (N/mm^2), F1 in N, A3 in mm^2, eps dimensionless."""
    f, a, e = _arr(f1_n, "F1"), _arr(a3_mm2, "A3"), _arr(strain, "strain")
    if np.any(a <= 0):
        raise ValueError("A3 (contact area, mm^2) must be > 0")
    if np.any(e <= 0):
        raise ValueError("the strain must be > 0 (compression taken positive)")
    return (f / a) / e


def shear_modulus(elastic_modulus, poisson) -> np.ndarray:
    """Eq. (3): G = E/(2(1 + nu)), in the units of E."""
    e, nu = _arr(elastic_modulus, "E"), _arr(poisson, "nu")
    if np.any(nu <= -1) or np.any(nu >= 0.5):
        raise ValueError("Poisson's ratio must lie in (-1, 0.5)")
    return e / (2.0 * (1.0 + nu))


def _angle(alpha_deg, name: str) -> np.ndarray:
    a = _arr(alpha_deg, name)
    if np.any(a < 0) or np.any(a >= 90):
        raise ValueError(f"{name} must be an incline angle in degrees, 0 <= angle < 90")
    return np.radians(a)


def static_friction(alpha1_deg) -> np.ndarray:
    """Eq. (4): f1 = tan(alpha1), alpha1 the critical sliding angle in degrees."""
    return np.tan(_angle(alpha1_deg, "alpha1"))


def rolling_friction(alpha2_deg) -> np.ndarray:
    """Eq. (5) read as the dimensionless rolling friction of EDEM and this engine: tan(alpha2)."""
    return np.tan(_angle(alpha2_deg, "alpha2"))


def rolling_lever_arm_mm(r_mm, alpha2_deg) -> np.ndarray:
    """Eq. (5) as printed: f2 = r tan(alpha2), a length (mm) when r is in mm."""
    r = _arr(r_mm, "r")
    if np.any(r <= 0):
        raise ValueError("r (mm) must be > 0")
    return r * np.tan(_angle(alpha2_deg, "alpha2"))


def restitution_from_velocities(v1_after, v2_after, v1_before, v2_before) -> np.ndarray:
    """Eq. (6) with velocities signed along the track: e = (Vp2 - Vp1)/(Vp3 - Vp4)."""
    v1a, v2a, v1b, v2b = (_arr(v, n) for v, n in ((v1_after, "Vp1"), (v2_after, "Vp2"),
                                                   (v1_before, "Vp3"), (v2_before, "Vp4")))
    approach = v1b - v2b
    if np.any(approach == 0):
        raise ValueError("a reading with Vp3 == Vp4 has no approach velocity: the bodies never meet")
    e = (v2a - v1a) / approach
    if np.any(e < 0):
        bad = np.flatnonzero(e < 0).tolist()
        raise ValueError(f"readings {bad} give bodies that still approach after the collision (e < 0): enter "
                         "velocities signed along one direction of the track, not as speeds")
    return e


def restitution_from_drop(rebound_height, drop_height) -> np.ndarray:
    """Eq. (7): e = sqrt(h/H), rebound h and drop H in the same units."""
    h, big_h = _arr(rebound_height, "h"), _arr(drop_height, "H")
    if np.any(big_h <= 0) or np.any(h < 0):
        raise ValueError("drop heights H must be > 0 and rebound heights h >= 0")
    return np.sqrt(h / big_h)


# --------------------------------------------------------------------------------------------
# statistics
# --------------------------------------------------------------------------------------------
def describe(values) -> dict:
    """n, mean, sample SD (n - 1), SE = SD/sqrt(n), and the population SD (n) for comparison."""
    v = _arr(values, "values").ravel()
    n = len(v)
    if n == 0:
        raise ValueError("no readings to describe")
    sd = float(np.std(v, ddof=1)) if n > 1 else float("nan")
    return {"n": n, "mean": float(np.mean(v)), "sd": sd, "se": sd / math.sqrt(n) if n > 1 else float("nan"),
            "sd_population": float(np.std(v, ddof=0)), "min": float(v.min()), "max": float(v.max())}


@dataclass(frozen=True)
class Reduction:
    test: str
    per_reading: pd.DataFrame        # the readings with the reduced quantities added
    summary: pd.DataFrame            # group, quantity, n, mean, sd, se, sd_population, min, max
    printed: pd.DataFrame            # printed summary rows vs computed (empty if the table has none)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        from doe.report import records
        return {"test": self.test, "summary": records(self.summary), "printed": records(self.printed),
                "per_reading": records(self.per_reading), "notes": list(self.notes)}


# --------------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------------
PRINTED_STATISTICS = {"mean": "mean", "average": "mean", "standard deviation": "sd", "sd": "sd",
                      "standard error": "se", "se": "se"}


def _short(column: str) -> str:
    """'A1 (mm)' -> 'A1'; 'alpha1 (deg)' -> 'alpha1'."""
    return re.split(r"[\s(\[]", str(column).strip(), maxsplit=1)[0]


def _printed_statistic(label: str) -> str | None:
    text = re.sub(r"\(.*?\)", "", str(label)).strip().lower()
    return PRINTED_STATISTICS.get(text)


def read_readings(path: str | Path, index: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A CSV of readings -> (readings, printed summary rows). Rows whose first (or `index`) column
    is a label such as Mean / Standard deviation (SD) / Standard error (SE) are the printed
    summary, kept apart to be compared with what is computed."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no such file: {path}")
    raw = pd.read_csv(p, dtype=str, keep_default_na=False, encoding="utf-8")
    if raw.empty:
        raise ValueError(f"{path} has no rows")
    key = index if index is not None else raw.columns[0]
    if key not in raw.columns:
        raise ValueError(f"index column {key!r} not in {list(raw.columns)}")
    is_stat = raw[key].map(lambda s: _printed_statistic(s) is not None)
    printed = raw[is_stat].copy()
    readings = raw[~is_stat].copy()
    return readings, printed


def _numeric(df: pd.DataFrame, cols) -> pd.DataFrame:
    out = df.copy()
    for c in cols:
        try:
            out[c] = pd.to_numeric(out[c].astype(str).str.replace("−", "-"), errors="raise")
        except (ValueError, TypeError):
            raise ValueError(f"column {c!r} holds non-numeric readings: {out[c].tolist()[:5]}") from None
    return out


def _decimals(text: str) -> int:
    s = str(text).strip()
    return len(s.split(".")[1]) if "." in s else 0


def reduce_readings(readings: pd.DataFrame, test: str, group: str | None = None, poisson: float | None = None,
                    printed: pd.DataFrame | None = None, index: str | None = None) -> Reduction:
    """Apply the test's equation to every reading and summarise per group (or per column when the
    table holds values already reduced, like the paper's Table 1)."""
    if test not in TESTS:
        raise ValueError(f"test {test!r} unknown; choose one of {', '.join(TESTS)}")
    notes: list[str] = []
    df = readings.copy()
    key = index
    if key is not None and key not in df.columns:
        raise ValueError(f"index column {key!r} not in {list(df.columns)}")
    short = {c: _short(c) for c in df.columns}
    by_short = {v: k for k, v in short.items()}
    need = REQUIRED[test]
    if group is not None and group not in df.columns:
        raise ValueError(f"group column {group!r} not in {list(df.columns)}")

    if all(n in by_short for n in need):
        cols = [by_short[n] for n in need]
        extra = [by_short[n] for n in ("strain", "B1", "B2", "r", "nu") if n in by_short and by_short[n] not in cols]
        df = _numeric(df, cols + extra)
        col = lambda n: df[by_short[n]].to_numpy(float)
        quantities = []
        if test == "poisson":
            df["poisson_ratio"] = poisson_ratio(col("A1"), col("A2"), col("B1"), col("B2"))
            quantities = ["poisson_ratio"]
        elif test == "modulus":
            if "strain" in by_short:
                strain = col("strain")
            elif "B1" in by_short and "B2" in by_short:
                strain = (col("B1") - col("B2")) / col("B1")
                notes.append("strain taken as (B1 - B2)/B1 from the length before and after")
            else:
                raise ValueError("the modulus test needs a strain column, or B1 and B2 to compute it")
            df["strain_used"] = strain
            df["elastic_modulus_mpa"] = elastic_modulus_mpa(col("F1"), col("A3"), strain)
            quantities = ["elastic_modulus_mpa"]
            nu = col("nu") if "nu" in by_short else (None if poisson is None else np.full(len(df), float(poisson)))
            if nu is not None:
                df["shear_modulus_mpa"] = shear_modulus(df["elastic_modulus_mpa"].to_numpy(float), nu)
                quantities.append("shear_modulus_mpa")
            else:
                notes.append("no Poisson's ratio (a nu column or --poisson): shear modulus not computed")
        elif test == "incline":
            df["static_friction"] = static_friction(col("alpha1"))
            quantities = ["static_friction"]
        elif test == "rolling":
            df["rolling_friction"] = rolling_friction(col("alpha2"))
            quantities = ["rolling_friction"]
            if "r" in by_short:
                df["rolling_lever_arm_mm"] = rolling_lever_arm_mm(col("r"), col("alpha2"))
                quantities.append("rolling_lever_arm_mm")
            notes.append("rolling_friction = tan(alpha2), the dimensionless coefficient of EDEM and this engine; "
                         "Eq. (5) as printed, r tan(alpha2), is reported as rolling_lever_arm_mm where r is given "
                         "(r read as the rolling radius, not the radius of gyration)")
        elif test == "collision":
            df["restitution"] = restitution_from_velocities(col("Vp1"), col("Vp2"), col("Vp3"), col("Vp4"))
            quantities = ["restitution"]
            notes.append("e = (Vp2 - Vp1)/(Vp3 - Vp4) with velocities signed along the track (the printed "
                         "ratio is -e with signed velocities)")
        else:
            df["restitution"] = restitution_from_drop(col("h"), col("H"))
            quantities = ["restitution"]
        groups = [(None, df)] if group is None else list(df.groupby(group, sort=False))
        rows = []
        for g, part in groups:
            for q in quantities:
                rows.append({"group": "all" if g is None else str(g), "quantity": q, **describe(part[q])})
        summary = pd.DataFrame(rows)
        compared = _compare_printed(printed, summary, None)
    else:
        values = [c for c in df.columns if c != key and c != group]
        try:
            df = _numeric(df, values)
        except ValueError:
            missing = [n for n in need if n not in by_short]
            raise ValueError(f"the {test} test needs columns {list(need)} (missing {missing}), or a table of "
                             "already reduced values with one numeric column per group") from None
        notes.append(f"no raw {test} columns ({', '.join(need)}): every numeric column is taken as already reduced "
                     f"{QUANTITY[test]} values, one group per column")
        rows = [{"group": c, "quantity": QUANTITY[test], **describe(df[c])} for c in values]
        summary = pd.DataFrame(rows)
        compared = _compare_printed(printed, summary, key)
    if len(compared):
        agree = bool(compared["agrees"].all())
        sample = compared[compared["statistic"] == "sd"]
        if len(sample):
            which = ("sample SD (n - 1)" if sample["agrees"].all() and not sample["population_agrees"].all()
                     else "population SD (n)" if sample["population_agrees"].all() and not sample["agrees"].all()
                     else "either SD definition (they round alike)" if sample["agrees"].all() else "neither SD definition")
            notes.append(f"the printed SD matches the {which}")
        notes.append("every printed summary cell agrees with the readings to its printed digits" if agree else
                     "some printed summary cells disagree with the readings: see `printed`")
    return Reduction(test=test, per_reading=df.reset_index(drop=True), summary=summary, printed=compared, notes=notes)


def _compare_printed(printed: pd.DataFrame | None, summary: pd.DataFrame, key: str | None) -> pd.DataFrame:
    """Printed Mean/SD/SE rows against the computed ones, to the printed number of decimals."""
    cols = ["group", "statistic", "printed", "computed", "decimals", "agrees", "population_sd", "population_agrees"]
    if printed is None or printed.empty or key is None:
        return pd.DataFrame(columns=cols)
    rows = []
    by_group = summary.set_index("group")
    for _, r in printed.iterrows():
        stat = _printed_statistic(r[key])
        for g in by_group.index:
            if g not in printed.columns or str(r[g]).strip() == "":
                continue
            text = str(r[g]).strip()
            d = _decimals(text)
            value = float(text)
            computed = float(by_group.loc[g, stat])
            tol = 0.5 * 10 ** (-d) + 1e-12
            pop = float(by_group.loc[g, "sd_population"]) if stat == "sd" else float("nan")
            rows.append({"group": g, "statistic": stat, "printed": value, "computed": computed, "decimals": d,
                         "agrees": abs(computed - value) <= tol, "population_sd": pop,
                         "population_agrees": bool(stat == "sd" and abs(pop - value) <= tol)})
    return pd.DataFrame(rows, columns=cols)


INDEX_NAMES = {"number", "no", "no.", "test", "#", "id", "run", "sample"}


def reduce_file(path: str | Path, test: str, group: str | None = None, poisson: float | None = None,
                index: str | None = None) -> Reduction:
    """Read a CSV of readings (with any printed summary rows) and reduce it. The first column is
    the run label when it is named like one (Number, No, Test, ...) or holds printed summary labels."""
    readings, printed = read_readings(path, index)
    if index is None:
        first = readings.columns[0]
        if str(first).strip().lower() in INDEX_NAMES or len(printed):
            index = first
    return reduce_readings(readings, test, group=group, poisson=poisson, printed=printed, index=index)
