"""The Gap tab: diagnosis of the sim-to-real gap (issue 7) as views of doe.diagnosis' tables.

  GapSession   the tab's headless state: the measured table (an uploaded CSV, the paper's data,
               or a digital twin), the candidate library and the calibration tests ticked, the
               last diagnosis. Its blocking methods (`make_twin`, `diagnose`) are what the tab
               runs in a worker thread (`start`); a failure raises ValueError and changes
               nothing (the previous table and result stay).
  SurrogateLab an injected surrogate in GapLab's place (app/gap.py): the same `diagnose` and a
               `twin` drawn from the surrogate itself, so the tab works without DEM runs.
               `synthetic_lab()` is a small invented linear battery for tests and pictures.
  GapTab       the viser panel over a GapSession (built inside the lab's "Gap" tab).

By default the session builds `app.gap.GapLab` lazily (the DEM battery, every run through the
run store): the surrogate is built on the first Diagnose, in the worker thread, with progress.
The formatting functions below only format doe's tables; nothing here computes a diagnosis.
"""
from __future__ import annotations

import html
import io
import json
import logging
import math
import re
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from app.gap import default_design_runs, paper_measured, parameters
from app.gui.tables import format_cell, markdown_table
from dem.effects import EFFECTS
from dem.materials import DEFAULT_MATERIAL_CARD, PAIR_PARAMETERS, load_card_table, load_material_card
from doe.diagnosis import (MEASURED_COLUMNS, RANGE_TEST, Candidate, Diagnosis, Parameter, Surrogate,
                           build_surrogate, check_design, diagnose, key_test, range_rows, read_measured,
                           surrogate_points)
from doe.plackett_burman import GENERATOR_ROWS
from doe.power import detectability

log = logging.getLogger("reposelab.gui")
MAX_CSV_BYTES = 5 << 20
NO_EFFECT = "none"
Z_LINE = 2.0   # the map's ±2 lines: a response the model misses by 2 sd or more


# --------------------------------------------------------------------------------------------
# measured tables
# --------------------------------------------------------------------------------------------
def parse_measured_csv(name: str, content: bytes, component: str | None = None) -> pd.DataFrame:
    """An uploaded CSV as a checked measured table (doe.diagnosis.read_measured)."""
    if len(content) > MAX_CSV_BYTES:
        raise ValueError(f"{name} is {len(content) >> 20} MiB; a measured table is a few rows "
                         f"(at most {MAX_CSV_BYTES >> 20} MiB)")
    try:
        text = content.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{name} is not a text file: upload a CSV with columns "
                         f"{', '.join(MEASURED_COLUMNS)}") from None
    if not text.strip():
        raise ValueError(f"{name} is empty: upload a CSV with columns {', '.join(MEASURED_COLUMNS)}")
    try:
        df = pd.read_csv(io.StringIO(text), skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as err:
        raise ValueError(f"{name} is not a readable CSV table ({str(err).splitlines()[0]}); give one row per "
                         f"measured response with columns {', '.join(MEASURED_COLUMNS)}") from None
    df.columns = [str(c).strip() for c in df.columns]
    try:
        return read_measured(df, component)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


# --------------------------------------------------------------------------------------------
# an injected surrogate in GapLab's place
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SurrogateBattery:
    """What the tab needs of a battery besides running it: its responses and their real sd."""

    response_keys: tuple[str, ...]
    replicate_sd: dict

    def keys(self) -> list[str]:
        return list(self.response_keys)

    def real_sd(self) -> dict[str, float]:
        return dict(self.replicate_sd)


@dataclass
class Twin:
    """A "real" material drawn from the surrogate: measured rows, and (apart) the truth."""

    measured: list[dict]
    truth: dict = field(default_factory=dict)


@dataclass
class SurrogateLab:
    """GapLab's interface over an injected surrogate: no DEM run anywhere."""

    surrogate_model: Surrogate
    calibration_tests: tuple[str, ...]
    real_sd_by_key: dict
    component: str = "seed"
    alpha: float = 0.01
    label: str = "injected surrogate"
    progress: Callable[[str], None] | None = None

    def __post_init__(self):
        missing = [k for k in self.surrogate_model.keys if not self.real_sd_by_key.get(k, 0) > 0]
        if missing:
            raise ValueError(f"give the real replicate sd of every response; missing {missing[:4]}")
        self.sim = SurrogateBattery(tuple(self.surrogate_model.keys), dict(self.real_sd_by_key))

    def surrogate(self) -> Surrogate:
        return self.surrogate_model

    def parameters(self) -> list[Parameter]:
        return list(self.surrogate_model.parameters)

    def candidates(self) -> list[Candidate]:
        return list(self.surrogate_model.candidates.values())

    def with_ranges(self, measured: pd.DataFrame) -> pd.DataFrame:
        if (measured["test"] == RANGE_TEST).any():
            return measured
        return pd.concat([measured, read_measured(range_rows(self.parameters(), self.component))], ignore_index=True)

    def diagnose(self, measured: pd.DataFrame, candidates: Sequence[str] | None = None) -> Diagnosis:
        measured = self.with_ranges(read_measured(measured, self.component))
        return diagnose(self.surrogate_model, measured, self.calibration_tests, candidates, self.alpha,
                        real_sd=self.sim.real_sd())

    def detectability(self, measured: pd.DataFrame, candidates: Sequence[str] | None = None,
                      replicates: int = 10) -> pd.DataFrame:
        measured = self.with_ranges(read_measured(measured, self.component))
        return detectability(self.surrogate_model, measured, self.calibration_tests, candidates, alpha=self.alpha,
                             replicates=replicates)

    def twin(self, effects: dict[str, float], seed: int, theta: dict | None = None) -> Twin:
        """The surrogate's responses with `effects` on (their signatures added), plus each
        response's real replicate noise (rng seeded with `seed`)."""
        sur = self.surrogate_model
        unknown = sorted(set(effects) - set(sur.effects))
        if unknown:
            raise ValueError(f"the surrogate has no signature of {unknown}; it knows {', '.join(sur.effects) or 'none'}")
        t = {p.name: p.nominal for p in sur.parameters} | dict(theta or {})
        y = sur.predict(np.array([t[p.name] for p in sur.parameters]))
        for name, strength in effects.items():
            y = y + sur.effects[name](float(strength))
        rng = np.random.default_rng(seed)
        rows = []
        for k, value in zip(sur.keys, y):
            test, response = k.split(".", 1)
            sd = float(self.sim.replicate_sd[k])
            rows.append({"test": test, "component": self.component, "response": response,
                         "value": float(value + rng.normal(0.0, sd)), "sd": sd})
        return Twin(rows, {"effects": dict(effects), "seed": int(seed), "theta": t,
                           "noise_free": dict(zip(sur.keys, map(float, y))), "source": self.label})


def component_parameters_from_card(component: str = "seed", card_path: str | Path = DEFAULT_MATERIAL_CARD,
                                   step_fraction: float = 0.25) -> list[Parameter]:
    """The component's pair parameters (with itself and with steel) at the card's calibrated
    values, their measured ranges of Tables 2-5, steps a quarter of those ranges."""
    materials = load_material_card(card_path)
    ranges = load_card_table(card_path).get("measured_range", {})
    out = []
    for other in (component, "steel"):
        pair = materials.pair(component, other)
        for p in PAIR_PARAMETERS:
            r = ranges.get(p, {}).get(f"{component}-{other}") or ranges.get(p, {}).get(f"{other}-{component}")
            if r is None:
                raise ValueError(f"the card has no measured range of {component}-{other} {p}")
            out.append(Parameter(f"{component}-{other}.{p}", float(getattr(pair, p)), step_fraction * (r[1] - r[0]),
                                 (float(r[0]), float(r[1]))))
    return out


# An invented battery: responses, their replicate sd, sensitivities per unit of each parameter
# (seed-seed mu_s, mu_r, e; seed-steel mu_s, mu_r, e) and effect signatures per unit strength.
# Plausible in sign, not measured: it stands in for dem/rigs/battery.py in tests and pictures.
_SYNTHETIC = {
    "angle_of_repose.angle_of_repose_deg": (0.8, (8, 60, 2, 3, 40, 1)),
    "incline.slide_angle_deg": (1.0, (0, 0, 0, 40, 5, 0)),
    "drop.rebound_ratio": (0.02, (0, 0, 0.2, 0, 0, 0.9)),
    "shear_box.friction_angle_deg": (1.0, (30, 40, 0, 0, 0, 0)),
    "hopper.discharge_rate_g_s": (1.5, (-30, -100, 5, -10, -20, 0)),
    "drum.dynamic_angle_deg": (1.0, (10, 80, -5, 0, 0, 0)),
}
_SYNTHETIC_CENTRE = {"incline.slide_angle_deg": 29.0, "drop.rebound_ratio": 0.42, "shear_box.friction_angle_deg": 31.0,
                     "hopper.discharge_rate_g_s": 40.0, "drum.dynamic_angle_deg": 33.0}
_SYNTHETIC_EFFECTS = {  # name: (unit strength, {response: change at the unit strength}, simulated strengths)
    "cohesion": (1e5, {"angle_of_repose.angle_of_repose_deg": 8.0, "shear_box.friction_angle_deg": 12.0,
                       "hopper.discharge_rate_g_s": -24.0, "drum.dynamic_angle_deg": 16.0,
                       "incline.slide_angle_deg": 2.0}, (1e5, 3e5)),
    "air_drag": (0.5, {"drop.rebound_ratio": -0.12, "hopper.discharge_rate_g_s": -12.0,
                       "angle_of_repose.angle_of_repose_deg": 1.2}, (0.5, 1.0)),
    "polydispersity": (0.05, {"hopper.discharge_rate_g_s": 16.0, "angle_of_repose.angle_of_repose_deg": -3.2,
                              "drum.dynamic_angle_deg": -2.0}, (0.05, 0.15)),
}


def synthetic_lab(component: str = "seed", card_path: str | Path = DEFAULT_MATERIAL_CARD,
                  seeds: Sequence[int] = (0, 1, 2)) -> SurrogateLab:
    """A SurrogateLab over an invented six-response battery (linear in the parameters, slightly
    curved in three effects, 5 % of the replicate sd as DEM noise), built the way GapLab builds
    its surrogate (doe.diagnosis.surrogate_points / build_surrogate). No DEM: for tests and the
    screenshot only; its numbers mean nothing about millet."""
    params = component_parameters_from_card(component, card_path)
    simulated = load_card_table(card_path).get("angle_of_repose_deg", {}).get("simulated_by_paper", {})
    centre = _SYNTHETIC_CENTRE | {"angle_of_repose.angle_of_repose_deg": float(simulated.get(component, 30.0))}
    keys = list(_SYNTHETIC)
    cands = [Candidate(n, EFFECTS[n].off, strengths) for n, (_, _, strengths) in _SYNTHETIC_EFFECTS.items()]

    def respond(point: dict) -> dict[str, float]:
        rng = np.random.default_rng(point["seed"])
        out = {}
        for k in keys:
            sd, slopes = _SYNTHETIC[k]
            y = centre[k] + sum(s * (point["theta"][p.name] - p.nominal) for s, p in zip(slopes, params))
            if point["effect"]:
                unit, signature, _ = _SYNTHETIC_EFFECTS[point["effect"]]
                x = (point["strength"] - EFFECTS[point["effect"]].off) / unit
                y += signature.get(k, 0.0) * x * (1.0 - 0.1 * x)
            out[k] = y + rng.normal(0.0, 0.05 * sd)
        return out

    pts = surrogate_points(params, cands, seeds)
    sur = build_surrogate(keys, params, cands, [respond(p) for p in pts], seeds)
    return SurrogateLab(sur, ("angle_of_repose", "incline", "drop"), {k: v[0] for k, v in _SYNTHETIC.items()},
                        component, label="synthetic linear battery (invented numbers, no DEM)")


# the Battery folder's choices of how the surrogate measures its sensitivities: design_runs
SENSITIVITIES = {"one step a parameter": 0, **{f"design, {n} runs": n for n in GENERATOR_ROWS}}


def _sensitivity_label(design_runs: int) -> str:
    return next(k for k, v in SENSITIVITIES.items() if v == design_runs)


# --------------------------------------------------------------------------------------------
# the tab's state
# --------------------------------------------------------------------------------------------
class GapSession:
    """Measured table + candidate library + calibration tests -> Diagnosis, with the last good
    result kept. `lab`: a GapLab-like object (app.gap.GapLab, SurrogateLab); None builds
    app.gap.GapLab(component, size, store) on first use (DEM battery runs, stored)."""

    def __init__(self, lab=None, component: str = "seed", size: str = "small",
                 store: str | Path | None = "runs/diagnosis.sqlite", card_path: str | Path = DEFAULT_MATERIAL_CARD,
                 alpha: float = 0.01, on_change: Callable[[], None] | None = None, design_runs: int | None = None):
        self._lab = lab
        self.injected = lab is not None
        self.component = lab.component if lab is not None else component
        self.size = size
        self.store = store
        # 0: one finite-difference step a parameter; None: the component's default (app.gap.GapLab)
        self.design_runs = default_design_runs(self.component) if design_runs is None else design_runs
        self.card_path = card_path
        self.alpha = alpha
        self.on_change = on_change or (lambda: None)
        self.measured: pd.DataFrame | None = None
        self.source = ""
        self.truth: dict | None = None       # a twin's truth: shown only beside a finished diagnosis
        self.measured_version = 0
        self.library: list[str] = self._library()
        self.candidates: list[str] = list(self.library)
        self.calibration: list[str] = []
        self.result: Diagnosis | None = None
        self.detectability: pd.DataFrame | None = None  # what the measured table could see (doe.power)
        self.result_inputs: dict = {}
        self.running: str | None = None
        self.progress_text = ""
        self.progress: tuple[int, int] = (0, 0)
        self.thread: threading.Thread | None = None
        self._lock = threading.Lock()
        if lab is not None:
            lab.progress = self._on_progress

    # ---- the lab ---------------------------------------------------------------------------
    def lab(self):
        """The GapLab (made on first use); a ValueError says why the DEM battery is unavailable."""
        if self._lab is None:
            try:
                from app.gap import GapLab
            except ImportError as err:
                raise ValueError(f"the DEM test battery cannot be loaded ({err}): the Gap tab needs "
                                 "dem/rigs/battery.py, or a lab started with a surrogate "
                                 "(start_lab(gap=GapSession(SurrogateLab(...))))") from None
            if self.store is not None:
                Path(self.store).parent.mkdir(parents=True, exist_ok=True)
            self._lab = GapLab(component=self.component, size=self.size, card=str(self.card_path),
                               store=self.store, progress=self._on_progress, alpha=self.alpha,
                               design_runs=self.design_runs)
        return self._lab

    def describe(self) -> str:
        if self.injected:
            return getattr(self._lab, "label", f"injected {type(self._lab).__name__}")
        how = f"a {self.design_runs}-run design" if self.design_runs else "one step a parameter"
        battery = f"DEM test battery ({self.size}, sensitivities from {how})"
        return f"{battery}; runs stored in `{self.store}`" if self.store else f"{battery}, runs not stored"

    def set_battery(self, size: str, store: str | None, design_runs: int | None = None) -> None:
        """Another battery size, run store or way of measuring the sensitivities (design_runs:
        0 for one step a parameter, else a Plackett-Burman design of that many runs over the
        measured ranges): the next Diagnose builds its surrogate anew."""
        if self.injected:
            raise ValueError("this lab diagnoses with an injected surrogate; the battery settings do not apply")
        if self.running:
            raise ValueError(f"{self.running} is running; wait for it to finish")
        design_runs = self.design_runs if design_runs is None else int(design_runs)
        if design_runs != self.design_runs:
            check_design(parameters(self.component, self.card_path), design_runs)  # before anything changes
        if (size, store, design_runs) != (self.size, self.store, self.design_runs):
            self.size, self.store, self.design_runs = size, store or None, design_runs
            self._lab = None
            self.on_change()

    def _library(self) -> list[str]:
        if self._lab is not None:
            return [c.name for c in self._lab.candidates()]
        try:
            from dem.rigs.twin import candidate_effects
        except ImportError:
            return list(EFFECTS)
        return candidate_effects(self.component)

    def _on_progress(self, message: str) -> None:
        self.progress_text = message
        m = re.search(r"(\d+)\s*/\s*(\d+)", message)
        if m:
            self.progress = (int(m.group(1)), int(m.group(2)))
        self.on_change()

    # ---- inputs ----------------------------------------------------------------------------
    def tests(self) -> list[str]:
        """The measured table's test families the calibration may use (not the measured ranges)."""
        if self.measured is None:
            return []
        return [t for t in dict.fromkeys(self.measured["test"].astype(str)) if t != RANGE_TEST]

    def _default_calibration(self, tests: list[str]) -> list[str]:
        try:
            wanted = {key_test(c) for c in (self.lab().calibration_tests or ())}
        except ValueError:
            wanted = set()
        chosen = [t for t in tests if t in wanted]
        if not chosen:
            chosen = [t for t in tests if "repose" in t][:1]
        return chosen

    def set_measured(self, measured: pd.DataFrame, source: str, truth: dict | None = None) -> pd.DataFrame:
        """Check a measured table and make it the one diagnosed (the last result stays shown)."""
        df = read_measured(measured, self.component)
        if self.injected or self._lab is not None:
            known = set(self.lab().sim.keys())
            unknown = sorted(k for k in df["key"] if k not in known and not k.startswith(RANGE_TEST + "."))
            if unknown:
                raise ValueError(f"responses the battery does not have: {unknown[:6]}; it measures "
                                 f"{', '.join(sorted(known))}")
        old = [c for c in self.calibration]
        self.measured = df[list(MEASURED_COLUMNS)].reset_index(drop=True)
        self.source, self.truth = source, truth
        tests = self.tests()
        kept = [t for t in old if t in tests]
        self.calibration = kept if kept and len(kept) < len(tests) else self._default_calibration(tests)
        self.measured_version += 1
        self.on_change()
        return self.measured

    def load_csv(self, name: str, content: bytes) -> pd.DataFrame:
        return self.set_measured(parse_measured_csv(name, content, self.component), f"uploaded file {name}")

    def use_paper_data(self) -> pd.DataFrame:
        lab = self.lab()
        table = paper_measured(self.component, lab.parameters(), lab.sim.keys(), lab.sim.real_sd(), self.card_path)
        return self.set_measured(table, "paper data: measured angle of repose (10 tests) and the measured "
                                        "ranges of Tables 2–5")

    def make_twin(self, effect: str, strength: float, seed: int) -> pd.DataFrame:
        """A digital twin (GapLab.twin: a DEM battery run with the effect on) as the measured table."""
        effects = {}
        if effect != NO_EFFECT:
            if effect not in EFFECTS:
                raise ValueError(f"unknown effect {effect!r}; choose {NO_EFFECT} or one of {', '.join(EFFECTS)}")
            effects[effect] = EFFECTS[effect].check(float(strength))
        seed = int(seed)
        if seed < 0:
            raise ValueError(f"twin seed {seed}: give a seed >= 0")
        self.progress_text = "simulating the twin's battery…"
        self.progress = (0, 0)
        self.on_change()
        case = self.lab().twin(effects, seed)
        label = effect_label(effects) if effects else "no effect"
        return self.set_measured(pd.DataFrame(case.measured), f"digital twin: {label}, seed {seed}", case.truth)

    def set_candidates(self, names: Sequence[str]) -> None:
        unknown = sorted(set(names) - set(self.library))
        if unknown:
            raise ValueError(f"effects {unknown} are not in the candidate library ({', '.join(self.library)})")
        self.candidates = [n for n in self.library if n in set(names)]

    def set_calibration(self, tests: Sequence[str]) -> None:
        self.calibration = list(tests)

    # ---- the diagnosis ---------------------------------------------------------------------
    def diagnose(self) -> Diagnosis:
        """Diagnose the measured table (blocking: the first call on the DEM battery builds the
        surrogate). A ValueError leaves the previous result in place."""
        if self.measured is None:
            raise ValueError("no measured table yet: upload a CSV, press 'Paper data' or make a twin")
        tests = self.tests()
        if not self.calibration:
            raise ValueError("tick at least one calibration test (the baseline is calibrated on those)")
        missing = [t for t in self.calibration if t not in tests]
        if missing:
            raise ValueError(f"calibration tests {missing} are not in the measured table ({', '.join(tests)})")
        lab = self.lab()
        if getattr(lab, "_surrogate", True) is None:  # GapLab's cache: the DEM runs are still to come
            self.progress_text = "building the surrogate from DEM battery runs (each stored for next time)…"
            self.progress = (0, 0)
            self.on_change()
        default = lab.calibration_tests
        lab.calibration_tests = tuple(self.calibration)  # for this diagnosis only
        try:
            result = lab.diagnose(self.measured, list(self.candidates))
            seen = lab.detectability(self.measured, list(self.candidates))
        finally:
            lab.calibration_tests = default
        self.result, self.detectability = result, seen
        self.result_inputs = {"source": self.source, "calibration_tests": list(self.calibration),
                              "candidates": list(self.candidates), "truth": self.truth,
                              "measured": self.measured.to_dict(orient="records"), "battery": self.describe()}
        self.on_change()
        return result

    def result_json(self) -> bytes:
        if self.result is None:
            raise ValueError("nothing diagnosed yet: press Diagnose first")
        out = self.result.to_json() | {"inputs": self.result_inputs}
        if self.detectability is not None:
            out["detectability"] = json.loads(self.detectability.to_json(orient="records"))
        return json.dumps(out, indent=2, default=_json_default).encode("utf-8")

    # ---- worker thread ---------------------------------------------------------------------
    def start(self, what: str, work: Callable[[], object],
              on_error: Callable[[str, Exception], None] | None = None) -> threading.Thread:
        """Run `work` in a daemon thread, one job at a time (a second raises ValueError at once)."""
        with self._lock:
            if self.running:
                raise ValueError(f"{self.running} is running; wait for it to finish")
            self.running = what
            self.progress_text, self.progress = "", (0, 0)

        def run():
            try:
                work()
            except ValueError as err:
                if on_error:
                    on_error(what, err)
            except Exception as err:  # a bug: say so, keep everything
                log.error("%s failed:\n%s", what, traceback.format_exc())
                if on_error:
                    on_error(what, RuntimeError(f"{type(err).__name__}: {err} (a bug, please report it)"))
            finally:
                self.running = None
                self.progress_text = ""
                self.on_change()

        self.thread = threading.Thread(target=run, name=f"reposelab-gap-{what.split()[0]}", daemon=True)
        self.thread.start()
        return self.thread


def _json_default(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return str(v)


# --------------------------------------------------------------------------------------------
# formatting (numbers only formatted, never computed)
# --------------------------------------------------------------------------------------------
def effect_label(effects: dict[str, float]) -> str:
    parts = []
    for name, value in effects.items():
        unit = EFFECTS[name].unit if name in EFFECTS else ""
        parts.append(f"{name} = {format_cell(float(value), 3)}" + (f" {unit}" if unit and unit != "-" else ""))
    return " + ".join(parts)


def _num(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format_cell(float(v), digits)


def _strength(name: str, value) -> str:
    unit = EFFECTS[name].unit if name in EFFECTS else ""
    return _num(value) + (f" {unit}" if unit and unit != "-" else "")


def verdict_text(d: Diagnosis, truth: dict | None = None, surrogate: str | None = None) -> str:
    """The verdict in words: no detectable gap / explained by X (strength, shrink) / unexplained;
    ties and the test that would separate them; the gate; what the surrogate was; a twin's truth."""
    g = d.gate
    cal = ", ".join(sorted(set(d.residual_map.loc[d.residual_map["role"] == "calibration", "test"])))
    gate = (f"held-out χ² {_num(g.get('held_out_chi2'))} on {g.get('held_out_dof')} (p {_num(g.get('held_out_p'))}), "
            f"calibration χ² {_num(g.get('calibration_chi2'))} on {_num(g.get('calibration_dof'))} "
            f"(p {_num(g.get('calibration_p'))}); gap when either p < α/2 = {_num(g.get('alpha', 0) / 2)}")
    lines = []
    if not d.gap_detected:
        lines.append(f"### No detectable gap\nThe baseline calibrated on **{cal}** predicts the held-out tests "
                     "within their uncertainty: no candidate effect is needed to explain these data.")
    elif d.best:
        row = d.ranking.set_index("effect").loc[d.best]
        e = EFFECTS.get(d.best)
        s = d.shrink
        about = (e.description[:1].upper() + e.description[1:] + ". ") if e else ""
        lines.append(f"### Explained by **{d.best}**\n{about}Estimated strength "
                     f"**{_strength(d.best, row['strength'])}** (95 % interval {_strength(d.best, row.get('strength_low'))}"
                     f" – {_strength(d.best, row.get('strength_high'))}).")
        if s.get("shrink") is not None:
            where = " over the responses the baseline misses by ≥ 2 sd" if s.get("gap_responses") else ""
            before = s.get("gap_rms_z_before", s.get("held_out_rms_z_before"))
            after = s.get("gap_rms_z_after", s.get("held_out_rms_z_after"))
            lines.append(f"Held-out RMS z{where}: {_num(before)} → {_num(after)}, "
                         f"**{100 * s['shrink']:.0f} % smaller**.")
    else:
        lines.append(f"### Unexplained gap\nThe held-out tests disagree with the baseline calibrated on **{cal}**, "
                     "and no candidate in the library explains it")
        if d.shrink.get("best_candidate"):
            lines[-1] += (f": the best, {d.shrink['best_candidate']}, still fails the gate after its refit "
                          f"(p {_num(d.shrink.get('best_candidate_refit_p'))})")
        lines[-1] += ". Consider an effect outside the library, two effects at once, or a test that is off."
    for t in d.ties:
        sep = t.get("separated_by") or {}
        if sep.get("response"):
            how = ("already measured: check its value and sd" if sep.get("measured") else "not measured yet: measure it")
            lines.append(f"Tied with **{t['effect']}** (score {_num(t.get('score_gap'))} lower, within 2): the test that "
                         f"separates them is `{sep['response']}` (their predictions differ by "
                         f"{_num(sep.get('separation_sd'))} sd; {how}).")
        else:
            lines.append(f"Tied with **{t['effect']}** (score {_num(t.get('score_gap'))} lower); no battery response "
                         "separates them.")
    lines.append(f"<small>Gate: {gate}." + (f" Surrogate: {surrogate}." if surrogate else "") + "</small>")
    if truth is not None:
        eff = truth.get("effects") or {}
        lines.append(f"> The twin's truth (the diagnosis never saw it): {effect_label(eff) if eff else 'no effect'}.")
    return "\n\n".join(lines)


def _pm(value, sd) -> str:
    return f"{_num(value, 4)} ± {_num(sd, 2)}"


def map_table(d: Diagnosis) -> pd.DataFrame:
    """The residual map as a table: one row per measured response, ⚠ where |z| >= 2."""
    r = d.residual_map
    return pd.DataFrame({"test": r["test"], "response": [k.split(".", 1)[1] for k in r["key"]],
                         "role": r["role"],
                         "measured ± sd": [_pm(v, e) for v, e in zip(r["measured"], r["sd"])],
                         "predicted ± sd": [_pm(v, e) for v, e in zip(r["predicted"], r["predicted_sd"])],
                         "z": r["z"], "": ["⚠" if abs(z) >= Z_LINE else "" for z in r["z"]]})


def ranking_table(d: Diagnosis) -> pd.DataFrame:
    """The candidates, best first: score, strength with its 95 % interval, explained share,
    held-out RMS z with the effect, refit p; ★ marks the chosen one."""
    r = d.ranking
    if r is None or not len(r):
        return pd.DataFrame({"effect": [], "score": []})
    out = pd.DataFrame({"": ["★" if e == d.best else "" for e in r["effect"]], "effect": r["effect"],
                        "score": r["score"]})
    if "strength_low" in r:
        out["strength (95 % interval)"] = [f"{_strength(e, s)} ({_num(lo)} – {_num(hi)})" for e, s, lo, hi in
                                           zip(r["effect"], r["strength"], r["strength_low"], r["strength_high"])]
    else:
        out["strength"] = [_strength(e, s) for e, s in zip(r["effect"], r["strength"])]
    if "explained_share" in r:
        out["explained share"] = [f"{100 * float(v):.0f} %" for v in r["explained_share"]]
    after = next((c for c in ("held_out_rms_z", "held_out_rms_z_cv") if c in r), None)
    if after:
        out["held-out RMS z"] = r[after]
    if "refit_p" in r:
        out["refit p"] = r["refit_p"]
    return out


def parameters_table(d: Diagnosis) -> pd.DataFrame:
    """Calibrated parameters against their measured ranges, baseline and with the chosen effect;
    values outside marked ⚠."""
    p = d.parameters

    def mark(value, inside, sd=None):
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            return ""
        text = _num(value, 4) if sd is None else _pm(value, sd)
        return text + ("" if inside is None or bool(inside) else " ⚠ outside")

    sds = p["baseline_sd"] if "baseline_sd" in p else [None] * len(p)
    out = pd.DataFrame({"parameter": p["parameter"],
                        "measured": [f"{_num(lo)} – {_num(hi)}" if math.isfinite(lo) else "none"
                                     for lo, hi in zip(p["measured_low"].astype(float), p["measured_high"].astype(float))],
                        "baseline": [mark(v, i, sd) for v, i, sd in zip(p["baseline"], p["baseline_inside"], sds)]})
    if "with_effect" in p:
        out[f"with {d.best}"] = [mark(v, i) for v, i in zip(p["with_effect"], p["with_effect_inside"])]
    return out


def detectability_table(seen: pd.DataFrame) -> pd.DataFrame:
    """What the measured table could see (doe.power.detectability): per candidate the gate's power
    at its farthest simulated strength, with ten lab replicates, and the strengths that give 50 %
    and 80 %; the first row is the gate's false-positive rate."""
    more = next((c for c in seen.columns if c.startswith("power_") and c.endswith("_replicates")), None)
    n = more.split("_")[1] if more else ""

    def reach(effect, value):
        return "beyond the simulated strengths" if value is None or not math.isfinite(float(value)) else \
            _strength(effect, value)

    out = pd.DataFrame({"effect": ["none (false positives)" if e == "none" else e for e in seen["effect"]],
                        "at strength": ["" if e == "none" else _strength(e, v)
                                        for e, v in zip(seen["effect"], seen["strength"])],
                        "power": [f"{100 * float(v):.0f} %" for v in seen["power"]]})
    if more:
        out[f"with {n} replicates"] = [f"{100 * float(v):.0f} %" for v in seen[more]]
    for t in ("0.5", "0.8"):
        col = f"strength_for_power_{t}"
        if col in seen:
            out[f"{100 * float(t):.0f} % power from"] = ["" if e == "none" else reach(e, v)
                                                      for e, v in zip(seen["effect"], seen[col])]
    if "strongest_response" in seen:
        out["carried by"] = ["" if e == "none" else (r or "") for e, r in zip(seen["effect"], seen["strongest_response"])]
    return out


def before_after_text(d: Diagnosis) -> str:
    s = d.shrink
    parts = [f"**Held-out RMS z** (baseline calibrated on the calibration tests): before **{_num(s.get('held_out_rms_z_before'))}**"]
    if s.get("held_out_rms_z_after") is not None:
        parts[0] += f" → with {d.best} **{_num(s['held_out_rms_z_after'])}**"
        if s.get("shrink_all_held_out") is not None:
            parts[0] += f" ({100 * s['shrink_all_held_out']:.0f} % smaller)"
    else:
        parts[0] += " (no effect chosen, nothing after)"
    if s.get("gap_responses"):
        parts.append(f"Over the gap ({', '.join(f'`{k}`' for k in s['gap_responses'])}): "
                     f"{_num(s.get('gap_rms_z_before'))} → {_num(s.get('gap_rms_z_after'))}")
    if s.get("shrink") is not None:
        parts.append(f"**Shrink: {100 * s['shrink']:.0f} %**")
    n_out = int(sum(1 for v in d.parameters["baseline_inside"] if v is False))
    parts.append(f"Calibrated parameters outside their measured range: baseline {n_out}"
                 + (f", with {d.best} {int(sum(1 for v in d.parameters['with_effect_inside'] if v is False))}"
                    if "with_effect_inside" in d.parameters else "")
                 + " (a value outside compensates for something the model lacks).")
    return "  \n".join(parts)


def residual_chart_html(rmap: pd.DataFrame, title: str = "Standardized residuals z = (measured − predicted) / sd") -> str:
    """Horizontal bars of z per response, grouped by test (calibration first), dashed ±2 lines;
    held-out bars blue (red past ±2), calibration bars grey."""
    if rmap is None or rmap.empty:
        return "<p><i>no diagnosis yet</i></p>"
    z = rmap["z"].to_numpy(float)
    top = max(3.0, float(np.nanmax(np.abs(z))) * 1.08) if np.isfinite(z).any() else 3.0
    top = min(top, 12.0)
    label_w, value_w = 150, 48

    def x(v):  # percent across the bar area, 0 at the centre
        return 50.0 + 50.0 * max(-top, min(top, v)) / top

    order = sorted(dict.fromkeys(rmap["test"]), key=lambda t: (rmap.loc[rmap["test"] == t, "role"] != "calibration").all())
    rows = []
    for test in order:
        g = rmap[rmap["test"] == test]
        roles = set(g["role"])
        tag = "calibration" if roles == {"calibration"} else "held-out" if roles == {"held-out"} else "mixed"
        rows.append(f'<div style="font-size:12px;font-weight:600;margin:6px 0 1px 0">{html.escape(str(test))} '
                    f'<span style="font-weight:400;color:#666">({tag})</span></div>')
        for r in g.itertuples():
            v = float(r.z)
            held = r.role != "calibration"
            colour = ("#d62728" if abs(v) >= Z_LINE else "#1c6dd0") if held else "#9aa5b1"
            a, b = sorted((x(0.0), x(v)))
            name = html.escape(str(r.key).split(".", 1)[1])
            clip = "›" if v > top else "‹" if v < -top else ""
            rows.append(
                f'<div style="display:flex;align-items:center;height:16px;margin:1px 0" title="{html.escape(str(r.key))}: '
                f'z = {v:+.2f} ({r.role})">'
                f'<div style="width:{label_w}px;font-size:11px;overflow:hidden;white-space:nowrap;text-overflow:ellipsis">'
                f'{name}</div><div style="flex:1;position:relative;height:12px;background:#f3f3f3">'
                f'<div style="position:absolute;left:{a:.2f}%;width:{b - a:.2f}%;top:0;bottom:0;background:{colour}"></div>'
                f'</div><div style="width:{value_w}px;font-size:11px;text-align:right">{clip}{v:+.2f}</div></div>')
    marks = ""
    for v, colour, style in ((-Z_LINE, "#d62728", "dashed"), (0.0, "#333", "solid"), (Z_LINE, "#d62728", "dashed")):
        marks += (f'<div style="position:absolute;left:{x(v):.2f}%;top:0;bottom:0;'
                  f'border-left:{1 if v == 0 else 2}px {style} {colour}"></div>')
    legend = (f'<div style="font-size:11px;color:#444;margin-top:4px">grey: calibration tests (fitted); blue: '
              f'held-out (predicted), red past the dashed ±{Z_LINE:g} lines; scale ±{top:.1f}</div>')
    return (f'<div><div style="font-weight:600;font-size:13px;margin-bottom:2px">{html.escape(title)}</div>'
            f'<div style="position:relative">'
            f'<div style="position:absolute;left:{label_w}px;right:{value_w}px;top:0;bottom:0;pointer-events:none">'
            f'{marks}</div>' + "".join(rows) + "</div>" + legend + "</div>")


# --------------------------------------------------------------------------------------------
# the viser panel
# --------------------------------------------------------------------------------------------
class GapTab:
    """The Gap tab's widgets over a GapSession. `host` is the ReposeLab (its server, notify,
    _guard and _download); build it inside the tab's `with` block. Long work (a twin, the first
    Diagnose on the DEM battery) runs in the session's worker thread; `tick()` (the GUI loop)
    redraws when the session changed."""

    def __init__(self, host, session: GapSession):
        import viser

        self.host = host
        self.session = session
        self._dirty = threading.Event()
        self._render_lock = threading.RLock()  # the GUI loop and callbacks both draw
        self._t_render = 0.0
        self._shown_version = -1
        self._shown_result = None
        session.on_change = self._dirty.set
        g = host.server.gui
        self.header = g.add_markdown(self._header())
        with g.add_folder("Measured data"):
            self.upload = g.add_upload_button("Upload measured CSV", icon=viser.Icon.UPLOAD, mime_type=".csv,text/csv",
                                              hint=f"columns {', '.join(MEASURED_COLUMNS)}; one row per response")
            self.upload.on_upload(host._guard("use the uploaded table", self._on_upload))
            self.paper = g.add_button("Paper data", icon=viser.Icon.BOOK,
                                      hint="the paper's measured angle of repose plus the measured ranges of Tables 2–5")
            self.paper.on_click(host._guard("use the paper's data", self._on_paper))
            self.measured_text = g.add_markdown("_no measured table: upload one, press 'Paper data' or make a twin_")
        with g.add_folder("Make a twin", expand_by_default=False):
            names = (NO_EFFECT, *EFFECTS)
            self.twin_effect = g.add_dropdown("Effect", names, initial_value=names[1])
            e = EFFECTS[names[1]]
            self.twin_strength = g.add_number("Strength", e.typical, min=min(e.bounds), max=max(e.bounds),
                                              step=_step(e.typical))
            self.twin_seed = g.add_number("Seed", 0, min=0, step=1)
            self.twin_about = g.add_markdown(_effect_about(names[1]))
            self.twin_effect.on_update(host._guard("choose the effect", self._on_twin_effect))
            self.twin_button = g.add_button("Make twin", icon=viser.Icon.DNA,
                                            hint="a 'real' material with the effect on, measured by the battery")
            self.twin_button.on_click(host._guard("make the twin", self._on_twin))
        with g.add_folder("Candidate library", expand_by_default=False):
            self.candidate_boxes = {}
            for name in session.library:
                cb = g.add_checkbox(name, name in session.candidates,
                                    hint=EFFECTS[name].description if name in EFFECTS else None)
                cb.on_update(host._guard("choose the candidates", self._on_candidates))
                self.candidate_boxes[name] = cb
        with g.add_folder("Calibration tests") as self.cal_folder:
            self.cal_note = g.add_markdown("_the measured table's tests appear here_")
        self.cal_boxes: dict[str, object] = {}
        if not session.injected:
            with g.add_folder("Battery", expand_by_default=False):
                self.size = g.add_dropdown("Battery size", ("small", "real"), initial_value=session.size,
                                           hint="particle counts of the bulk tests")
                self.store = g.add_text("Run store (.sqlite)", str(session.store or ""))
                self.sensitivities = g.add_dropdown(
                    "Sensitivities", tuple(SENSITIVITIES), initial_value=_sensitivity_label(session.design_runs),
                    hint="one DEM run a parameter step, or a Plackett-Burman design over the measured ranges, "
                         "whose every run informs every sensitivity: for a battery whose runs scatter as much "
                         "as a step moves them (a cluster pile)")
                for h in (self.size, self.store, self.sensitivities):
                    h.on_update(host._guard("change the battery", lambda e: session.set_battery(
                        self.size.value, self.store.value.strip() or None, SENSITIVITIES[self.sensitivities.value])))
        self.run_button = g.add_button("Diagnose", icon=viser.Icon.STETHOSCOPE, color="green")
        self.run_button.on_click(host._guard("diagnose", self._on_diagnose))
        self.progress = g.add_progress_bar(0.0, visible=False, animated=True)
        self.status = g.add_markdown("")
        self.verdict = g.add_markdown("")
        with g.add_folder("Residual map", visible=False) as self.map_folder:
            self.map_chart = g.add_html("")
            with g.add_folder("Residual table", expand_by_default=False):
                self.map_text = g.add_markdown("")
        with g.add_folder("Ranking", visible=False) as self.rank_folder:
            self.rank_text = g.add_markdown("")
        with g.add_folder("Before / after", visible=False) as self.after_folder:
            self.after_text = g.add_markdown("")
            self.params_text = g.add_markdown("")
        with g.add_folder("What this table could see", visible=False, expand_by_default=False) as self.power_folder:
            self.power_text = g.add_markdown("")
        self.save = g.add_button("Save diagnosis (.json)", icon=viser.Icon.DOWNLOAD, disabled=True)
        self.save.on_click(host._guard("save the diagnosis", lambda e: host._download(
            e, "diagnosis.json", session.result_json())))
        self.render()

    def _header(self) -> str:
        s = self.session
        return (f"**Sim-to-real gap** of the **{s.component}**: calibrate the baseline on the calibration tests, "
                f"predict the held-out ones, rank the candidate effects. Surrogate: {s.describe()}.")

    # ---- callbacks -------------------------------------------------------------------------
    def _on_upload(self, event) -> None:
        f = self.upload.value
        table = self.session.load_csv(f.name, f.content)
        self.render()
        self.host.notify("Measured table loaded", f"{f.name}: {len(table)} rows, tests {', '.join(self.session.tests())}",
                         event.client, kind="info")

    def _on_paper(self, event) -> None:
        self.session.use_paper_data()
        self.render()

    def _on_twin_effect(self, event) -> None:
        name = self.twin_effect.value
        self.twin_about.content = _effect_about(name)
        if name in EFFECTS:
            e = EFFECTS[name]
            self.twin_strength.min, self.twin_strength.max = min(e.bounds), max(e.bounds)
            self.twin_strength.step = _step(e.typical)
            self.twin_strength.precision = max(0, -math.floor(math.log10(_step(e.typical))))
            self.twin_strength.value = e.typical
            self.twin_strength.disabled = False
        else:
            self.twin_strength.disabled = True

    def _on_twin(self, event) -> None:
        s = self.session
        effect, strength, seed = self.twin_effect.value, float(self.twin_strength.value), int(self.twin_seed.value)
        if effect in EFFECTS:
            EFFECTS[effect].check(strength)  # refuse at once, before the thread starts
        s.start("making the twin", lambda: s.make_twin(effect, strength, seed), self._failed(event.client, "Make twin"))
        self.render()

    def _on_candidates(self, event) -> None:
        self.session.set_candidates([n for n, cb in self.candidate_boxes.items() if cb.value])

    def _on_calibration(self, event) -> None:
        self.session.set_calibration([t for t, cb in self.cal_boxes.items() if cb.value])

    def _on_diagnose(self, event) -> None:
        s = self.session
        self._on_candidates(event)
        self._on_calibration(event)
        if s.measured is None:
            raise ValueError("no measured table yet: upload a CSV, press 'Paper data' or make a twin")
        if not s.calibration:
            raise ValueError("tick at least one calibration test (the baseline is calibrated on those)")
        s.start("diagnosing", s.diagnose, self._failed(event.client, "Diagnose"))
        self.render()

    def _failed(self, client, button: str):
        def on_error(what: str, err: Exception) -> None:
            self.host.notify(f"Could not finish {what}", f"{err}. Change that and press '{button}' again; the "
                             "measured table and the last diagnosis are kept.", client)
        return on_error

    # ---- drawing ---------------------------------------------------------------------------
    def _rebuild_calibration(self) -> None:
        s = self.session
        for cb in self.cal_boxes.values():
            cb.remove()
        self.cal_boxes = {}
        g = self.host.server.gui
        with self.cal_folder:
            for t in s.tests():
                cb = g.add_checkbox(t, t in s.calibration, hint=f"calibrate the baseline on {t} (else it is held out)")
                cb.on_update(self.host._guard("choose the calibration tests", self._on_calibration))
                self.cal_boxes[t] = cb
        ranges = s.measured is not None and (s.measured["test"] == RANGE_TEST).any()
        self.cal_note.content = ("Ticked: fitted. Unticked: held out and predicted"
                                 + ("; the measured ranges are always held out." if ranges else
                                    "; the measured ranges of Tables 2–5 are added and held out."))

    def render(self) -> None:
        with self._render_lock:
            self._render()

    def _render(self) -> None:
        s = self.session
        header = self._header()
        if self.header.content != header:
            self.header.content = header
        if s.measured_version != self._shown_version:
            self._shown_version = s.measured_version
            self._rebuild_calibration()
            if s.measured is not None:
                shown = s.measured.drop(columns=["component"])
                self.measured_text.content = (f"**{s.source}** · {s.component} · {len(shown)} rows\n\n"
                                              + markdown_table(shown))
        busy = s.running is not None
        self.run_button.disabled = self.twin_button.disabled = busy
        self.paper.disabled = self.upload.disabled = busy
        self.progress.visible = busy
        done, total = s.progress
        self.progress.value = 100.0 * done / total if total else 100.0
        self.status.content = f"_{s.running}: {s.progress_text}_" if busy and s.progress_text else (
            f"_{s.running}…_" if busy else "")
        if s.result is not None and s.result is not self._shown_result:
            self._shown_result = d = s.result
            self.verdict.content = verdict_text(d, s.result_inputs.get("truth"), s.result_inputs.get("battery"))
            self.map_chart.content = residual_chart_html(d.residual_map)
            self.map_text.content = markdown_table(map_table(d), digits=4, max_rows=80)
            self.rank_text.content = ("_no candidate ticked_" if not len(d.ranking) else
                                      markdown_table(ranking_table(d), digits=4))
            self.after_text.content = before_after_text(d)
            self.params_text.content = "**Calibrated parameters vs measured ranges**\n\n" + markdown_table(parameters_table(d))
            seen = s.detectability
            self.power_text.content = "" if seen is None else (
                "The gap gate's power for a material at the surrogate's centre: how likely this table's "
                "tests are to flag each candidate (\"no detectable gap\" rules out only what they could see).\n\n"
                + markdown_table(detectability_table(seen)))
            for f in (self.map_folder, self.rank_folder, self.after_folder, self.power_folder):
                f.visible = True
            self.save.disabled = False

    def tick(self, now: float | None = None) -> None:
        now = time.perf_counter() if now is None else now
        if self._dirty.is_set() and now - self._t_render >= 0.25:
            self._t_render = now
            self._dirty.clear()
            self.render()


def _step(typical: float) -> float:
    if typical == 0:
        return 0.01
    return 10.0 ** (math.floor(math.log10(abs(typical))) - 1)


def _effect_about(name: str) -> str:
    if name not in EFFECTS:
        return "_no effect: the twin is the baseline model itself (a null case)_"
    e = EFFECTS[name]
    return (f"{e.description}. Strength: {e.parameter} ({e.unit}), off at {e.off:g}, typical {e.typical:g}, "
            f"allowed {e.bounds[0]:g}–{e.bounds[1]:g}.")
