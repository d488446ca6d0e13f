"""The bridge from the lifting-cylinder rig to a calibration pipeline.

* `FactorTarget`: which contact parameter of which material pair a design factor sets.
* `PileSimulator`: the `simulate(runs) -> responses` function a staged calibration calls
  (doe.pipeline): for each row it sets the factor values on the base material card, pours and
  lifts with the row's random seed and returns the pile's angle. It holds only plain data, so
  it pickles to worker processes and Dask workers.
* `load_calibration_config`: the default factor table, steps, target and rig of a component,
  read from assets/calibration/<component>.toml (which names the paper table or the measured
  range every number comes from) with a user file laid over it.
* `range_flags`: which calibrated values leave the independently measured ranges of
  Tables 2-5 (such a value compensates for something the model lacks).
* `calibrated_card` / `card_toml`: the material card a calibration writes, readable by
  `load_material_card` (and so by `reposelab pile --material CARD`).

dem does not import doe: the design, ANOVA and stage logic live in doe, and app joins them.
"""
from __future__ import annotations

import copy
import csv
import hashlib
import json
import logging
import math
import re
import time
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from dem.contact import ContactModel
from dem.materials import (ASSETS_DIR, PAIR_PARAMETERS, MaterialSet, _PAIR_BOUNDS, load_card_table,
                           load_material_card, pair_key)
from dem.measure import PileAngle, measure_pile_angle
from dem.rigs.lifting_cylinder import (DEFAULT_DT_FRACTION, LiftingCylinderGeometry, LiftingCylinderTest, Pour,
                                      geometry_from_table, toe_spread)
from dem.simulation import SimulationDiverged, threads_for

log = logging.getLogger(__name__)

COMPONENTS = ("seed", "cluster", "stalk", "mixture")
CONFIG_DIR = ASSETS_DIR / "calibration"
PAPER_DIR = ASSETS_DIR / "paper"
# The pile readings a calibration can match to a measured angle (pile_responses; dem/measure.py):
# the flank fit's mean over the sides, the chord from the apex to the toe, and the fitted cone.
ANGLE_RESPONSES = ("angle_of_repose_deg", "chord_angle_deg", "cone_angle_deg")
# Physical limits of the pair parameters for the ascent path and the surface region: the engine's
# own validity bounds (dem.materials), so the path stops where the engine would refuse the value.
PHYSICAL_LIMITS = {name: tuple(bounds) for name, bounds in _PAIR_BOUNDS.items()}


# --------------------------------------------------------------------------------------------
# factors
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FactorTarget:
    """Design factor `name` sets `parameter` (static_friction | rolling_friction | restitution)
    of the material pair a-b."""

    name: str
    a: str
    b: str
    parameter: str

    def __post_init__(self):
        if self.parameter not in PAIR_PARAMETERS:
            raise ValueError(f"factor {self.name!r}: parameter {self.parameter!r} unknown; "
                             f"choose one of {', '.join(PAIR_PARAMETERS)}")

    @property
    def pair(self) -> str:
        return f"{self.a}-{self.b}"

    @property
    def label(self) -> str:
        return f"{self.pair}.{self.parameter}"


def parse_pair_parameter(text: str) -> tuple[str, str, str]:
    """'seed-steel.rolling_friction' -> ('seed', 'steel', 'rolling_friction')."""
    try:
        pair, parameter = text.strip().split(".")
        a, b = pair.split("-")
    except ValueError:
        raise ValueError(f"cannot read {text!r}: write PAIR.PARAMETER, e.g. seed-steel.rolling_friction") from None
    if parameter not in PAIR_PARAMETERS:
        raise ValueError(f"{text!r}: parameter {parameter!r} unknown; choose one of {', '.join(PAIR_PARAMETERS)}")
    return a.strip(), b.strip(), parameter.strip()


# --------------------------------------------------------------------------------------------
# the simulate function
# --------------------------------------------------------------------------------------------
_TEMPLATE_CACHE: dict = {}  # per process: (card, key) -> template (cluster fills take a second)


@dataclass(frozen=True)
class PileSimulator:
    """simulate(runs) for doe.pipeline: one lifting-cylinder pile per row.

    component: "seed" pours `n_particles` spheres of the card's seed model radius (optionally
        spread by radius_sd_m); "cluster", "stalk", "mixture" pour a shapes population drawn
        from `mixture` (a shapes.MixtureSpec) with the row's seed.
    factors: which pair parameter each factor column sets (actual units).
    card_path / contact_set: the base material card and its pair table; `fixed` holds
        (a, b, parameter, value) set on it before the factors.
    threads: numba threads per pile (1 when several piles run side by side).
    snapshot_dir: if set, each pile's final spheres are saved there as pile_<seed>.npz.
    """

    component: str
    factors: tuple[FactorTarget, ...]
    n_particles: int
    card_path: str
    contact_set: str = "calibrated"
    fixed: tuple[tuple[str, str, str, float], ...] = ()
    geometry: LiftingCylinderGeometry = field(default_factory=LiftingCylinderGeometry)
    rolling: str = "edem"
    dt_fraction: float = DEFAULT_DT_FRACTION
    force_velocity: str = ContactModel.force_velocity  # dem.contact.FORCE_VELOCITIES
    radius_sd_m: float = 0.0
    mixture: object | None = None  # shapes.MixtureSpec for clusters, stalks and mixtures
    threads: int | None = 1
    snapshot_dir: str | None = None

    def __post_init__(self):
        if self.component not in COMPONENTS:
            raise ValueError(f"component {self.component!r} unknown; choose one of {', '.join(COMPONENTS)}")
        if self.component == "seed" and self.mixture is not None:
            raise ValueError("the seed pile pours spheres of the card's seed radius; leave `mixture` unset")
        if self.component != "seed" and self.mixture is None:
            raise ValueError(f"a {self.component} pile needs a `mixture` (shapes.MixtureSpec) saying what is poured")
        if isinstance(self.n_particles, bool) or int(self.n_particles) != self.n_particles or self.n_particles < 10:
            raise ValueError(f"n_particles must be an integer >= 10, got {self.n_particles!r}")
        self.contact_model()  # refuses an unknown rolling model or force velocity
        names = [f.name for f in self.factors]
        if not names:
            raise ValueError("a PileSimulator needs at least one factor")
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"factor names must be unique; repeated: {dupes}")
        labels = [f.label for f in self.factors]
        same = sorted({lab for lab in labels if labels.count(lab) > 1})
        if same:
            raise ValueError(f"two factors set the same pair parameter {same}; give each parameter one factor")
        self.geometry.validate()
        materials = self.materials()  # refuses unknown materials in the card
        for f in self.factors:
            materials.index(f.a), materials.index(f.b)

    # the material set -----------------------------------------------------------------------
    def materials(self, values: Mapping[str, float] | None = None) -> MaterialSet:
        """The base card with `fixed` and then the factor `values` applied."""
        ms = load_material_card(self.card_path, self.contact_set)
        for a, b, parameter, value in self.fixed:
            ms = ms.with_pair_value(a, b, parameter, float(value))
        by_name = {f.name: f for f in self.factors}
        for name, value in (values or {}).items():
            f = by_name[name]
            ms = ms.with_pair_value(f.a, f.b, f.parameter, float(value))
        ms.validate()
        return ms

    def settings(self) -> dict:
        """Everything that decides a pile's result except the factor values and the seed."""
        mixture = None
        if self.mixture is not None:
            mixture = json.loads(json.dumps(asdict(self.mixture), default=str))
        card = Path(self.card_path)
        return {
            "component": self.component, "n_particles": int(self.n_particles),
            "factors": [asdict(f) for f in self.factors],
            "card_path": str(card), "card_sha256": hashlib.sha256(card.read_bytes()).hexdigest(),
            "contact_set": self.contact_set, "fixed": [list(x) for x in self.fixed],
            "geometry": _fingerprinted_geometry(self.geometry), "rolling": self.rolling, "dt_fraction": self.dt_fraction,
            "radius_sd_m": self.radius_sd_m, "mixture": mixture,
        } | ({} if self.force_velocity == "predicted" else {"force_velocity": self.force_velocity}) \
          | ({} if self.component == "seed" else {"critical_time": "clump-aware"})
        # (each written only where it is not what the older stores were made with, so that their
        # fingerprints still match: clump piles step in the clumps' critical time since
        # 2026-12-22, dem.timestep.clump_step_ratio, and their older piles are not reused)

    def contact_model(self) -> ContactModel:
        return ContactModel(rolling=self.rolling, force_velocity=self.force_velocity)

    def fingerprint(self) -> str:
        """A short hash of `settings()`. Threads and snapshots do not change a result, nor does
        where the checkout lies: the card counts by its file name and its content's hash, so a
        store still resumes its calibration from a clone in another folder."""
        settings = self.settings()
        settings["card_path"] = Path(settings["card_path"]).name
        payload = json.dumps(settings, sort_keys=True, default=str)
        return hashlib.sha256(payload.encode()).hexdigest()[:10]

    # one pile ---------------------------------------------------------------------------------
    def pour(self, seed: int):
        """What a pile of this simulator pours at `seed` (a lifting_cylinder.Pour; None for seeds,
        which the rig makes itself): the mixture's population drawn with that seed."""
        if self.component == "seed":
            return None
        from shapes import load_shape_data, sample_population  # shapes sits below dem

        data = load_shape_data(material_path=self.card_path)
        population = sample_population(int(self.n_particles), self.mixture, rng_seed=int(seed), data=data)
        templates = {}
        for key, ref in population.references.items():
            cache_key = (str(self.card_path), key)
            if cache_key not in _TEMPLATE_CACHE:
                _TEMPLATE_CACHE[cache_key] = _build_template(ref, data)
            templates[key] = _TEMPLATE_CACHE[cache_key]
        return Pour.population(population, templates)

    def pile(self, values: Mapping[str, float], seed: int, dt_fraction: float | None = None):
        """The PileResult of one pile with these factor values and random seed (run on `threads`
        numba threads; the caller's thread count is restored afterwards), at the simulator's
        dt_fraction unless another is given."""
        materials = self.materials(values)
        radius = None
        if self.component == "seed":
            radius = float(load_card_table(self.card_path)["shape"]["seed"]["model_radius_m"]["value"])
        test = LiftingCylinderTest(materials, self.contact_model(), n_particles=int(self.n_particles),
                                   seed=int(seed), component="seed", radius_m=radius, radius_sd_m=self.radius_sd_m,
                                   geometry=self.geometry, pour=self.pour(seed),
                                   dt_fraction=self.dt_fraction if dt_fraction is None else dt_fraction)
        with threads_for(self.threads):
            return test.run()

    def __call__(self, runs: pd.DataFrame) -> pd.DataFrame:
        """One row of responses per row of `runs` (factor columns in actual units and `seed`).

        angle_of_repose_deg: the rig's reading (mean over the sides it could read). A pile that no
            side can read (no bin stands two diameters above the plate: a layer, not a heap) is
            recorded as 0 deg with sides_read = 0, so a calibration can go on; angle_sd_deg is 0
            where fewer than two sides were read.
        chord_angle_deg: the toe-to-apex reading (dem.measure); 0 deg, likewise, on a pile under
            about 4.5 diameters high, which it does not read."""
        if "seed" not in runs.columns:
            raise ValueError("the runs table needs a `seed` column (one random seed per pile)")
        names = {f.name for f in self.factors}
        unknown = [c for c in runs.columns if c != "seed" and c not in names]
        if unknown:
            raise ValueError(f"columns {unknown} are not factors of this simulator; its factors are {sorted(names)}")
        out = []
        for _, row in runs.iterrows():
            values = {c: float(row[c]) for c in runs.columns if c != "seed"}
            seed = int(row["seed"])
            start = time.perf_counter()
            dt_fraction = self.dt_fraction
            try:
                try:
                    result = self.pile(values, seed)
                except SimulationDiverged as first:
                    # one retry of the same pile from the start at half the timestep: a stalk pile
                    # went unstable at 20% of the Rayleigh time and runs at 10% (README, the stalk
                    # calibration); the timestep used is recorded with the pile
                    dt_fraction = 0.5 * self.dt_fraction
                    log.warning("%s pile with %s, seed %d diverged (%s); rerunning it at dt_fraction %.3g",
                                self.component, json.dumps(values), seed, first, dt_fraction)
                    result = self.pile(values, seed, dt_fraction=dt_fraction)
            except SimulationDiverged as e:  # name the pile, so it can be rerun alone
                raise SimulationDiverged(f"{self.component} pile with {json.dumps(values)}, seed {seed}, diverged at "
                                         f"dt_fraction {self.dt_fraction} and again at {dt_fraction}: {e}",
                                         e.last_good_state, e.last_good_step) from e
            out.append(pile_responses(result.pile) | {
                "bed_height_mm": float(result.bed_height_m * 1e3),  # the lifted column's height (rig check)
                "sim_time_s": float(result.sim_time_s),
                "wall_time_s": float(time.perf_counter() - start),
                "dt_fraction": float(dt_fraction),
            })
            if self.snapshot_dir:
                write_snapshot(self.snapshot_dir, seed, values, result.positions_m, result.radii_m, result.pile,
                               result.sphere_materials)
        return pd.DataFrame(out, index=runs.index)


def pile_responses(pile: PileAngle) -> dict[str, float]:
    """The responses a calibration records from one pile reading (see `__call__`)."""
    angles = [a for a in pile.angles_by_side_deg if a is not None and math.isfinite(a)]
    return {
        "angle_of_repose_deg": float(np.mean(angles)) if angles else 0.0,
        "angle_sd_deg": float(np.std(angles, ddof=1)) if len(angles) > 1 else 0.0,
        "chord_angle_deg": _finite(pile.chord_angle_deg),
        "cone_angle_deg": _finite(pile.cone_angle_deg),
        "sides_read": float(len(angles)),
        "pile_height_mm": _finite(pile.height_m * 1e3),
        "toe_radius_mm": _finite(pile.toe_radius_m * 1e3),
    }


def runs_toe_spread(runs: pd.DataFrame, geometry: LiftingCylinderGeometry) -> pd.Series:
    """Each recorded pile's toe radius over the cylinder's radius (lifting_cylinder.toe_spread;
    empty where the runs carry no toe)."""
    if "toe_radius_mm" not in runs.columns:
        return pd.Series(dtype=float)
    toe_m = pd.to_numeric(runs["toe_radius_mm"], errors="coerce").dropna() * 1e-3
    return toe_spread(toe_m, geometry.cylinder_inner_diameter_m)


def unread_piles(runs: pd.DataFrame, response: str) -> pd.Series:
    """True where a pile could not be read and its `response` is the 0 deg placeholder
    `PileSimulator.__call__` records: no side read (the flank reading) or a pile under the
    chord's height floor (the chord). Such a 0 is a bound (the pile is low), not a measurement."""
    if response == "angle_of_repose_deg" and "sides_read" in runs.columns:
        return pd.to_numeric(runs["sides_read"], errors="coerce").eq(0)
    if response in ANGLE_RESPONSES:
        return pd.to_numeric(runs[response], errors="coerce").eq(0.0)
    return pd.Series(False, index=runs.index)  # heights, widths: every pile has one


# Geometry fields added after run stores were written, with the value that gives the piles the
# stores hold: left out of a fingerprint at that value, so those stores stay valid.
_GEOMETRY_ADDED = {"lay_flat": False, "fill_packing": "lattice", "lift_until_clear": False,
                   "fill_until_settled": False}


def _fingerprinted_geometry(geometry: LiftingCylinderGeometry) -> dict:
    g = asdict(geometry)
    return {k: v for k, v in g.items() if not (k in _GEOMETRY_ADDED and v == _GEOMETRY_ADDED[k])}


@dataclass
class PileSnapshot:
    """A pile a calibration saved (`pile_<seed>.npz`), read again with the current reader."""
    seed: int
    values: dict            # the factor values it ran with
    positions_m: np.ndarray  # sphere centres (component spheres of clumps), the base's spill removed
    radii_m: np.ndarray
    pile: PileAngle
    materials: np.ndarray | None = None  # material name per sphere (None in snapshots older than it)


def write_snapshot(folder, seed: int, values: Mapping[str, float], positions_m: np.ndarray, radii_m: np.ndarray,
                   pile: PileAngle, materials: np.ndarray | None = None) -> Path:
    """Save a pile as `folder/pile_<seed>.npz`: every sphere (with its material name, so a viewer
    can colour a mixture), the factor values, and what the reader needs to read it again the
    same way (bin width, number of sides)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"pile_{int(seed)}.npz"
    extra = {} if materials is None else {"materials": np.asarray(materials, dtype=str)}
    np.savez_compressed(path, positions_m=positions_m, radii_m=radii_m, angle_deg=pile.angle_deg, **extra,
                        angles_by_side_deg=np.array(pile.angles_by_side_deg, float), toe_radius_m=pile.toe_radius_m,
                        values=json.dumps(dict(values)), bin_m=pile.bin_m, n_sides=len(pile.angles_by_side_deg))
    return path


def read_snapshot(path) -> PileSnapshot:
    """Load a saved pile and read it with the current `dem.measure` reader. Snapshots written
    before they recorded the reader's bin width were all of seeds, read with the mean sphere
    diameter on 8 sides: those defaults are assumed for them."""
    path = Path(path)
    try:
        seed = int(path.stem.split("_", 1)[1])
        with np.load(path) as d:
            x, r = d["positions_m"], d["radii_m"]
            bin_m = float(d["bin_m"]) if "bin_m" in d else None
            n_sides = int(d["n_sides"]) if "n_sides" in d else 8
            values = json.loads(str(d["values"])) if "values" in d else {}
            materials = d["materials"] if "materials" in d else None
    except (OSError, KeyError, IndexError, ValueError) as e:
        raise ValueError(f"{path}: not a pile snapshot written by a calibration (pile_<seed>.npz): {e}") from e
    on_base = x[:, 2] > -r
    x, r = x[on_base], r[on_base]
    materials = None if materials is None or len(materials) != len(on_base) else materials[on_base]
    return PileSnapshot(seed, values, x, r, measure_pile_angle(x, r, bin_m=bin_m, n_sides=n_sides), materials)


def reread_snapshot(path) -> tuple[int, dict[str, float]]:
    """(random seed, responses) of a saved pile read again with the current reader, so a better
    reader can be applied to piles already simulated."""
    snap = read_snapshot(path)
    return snap.seed, pile_responses(snap.pile)


def _finite(v: float) -> float:
    return float(v) if v is not None and math.isfinite(v) else 0.0


def _build_template(ref: dict, data):
    from shapes import cluster_template, seed_template, stalk_template

    if ref["component"] == "seed":
        return seed_template(data=data)
    if ref["component"] == "cluster":
        return cluster_template(ref["kind"], data=data)
    return stalk_template(ref["length_m"], ref["diameter_m"], data=data)


# --------------------------------------------------------------------------------------------
# configuration: assets/calibration/<component>.toml with a user file laid over it
# --------------------------------------------------------------------------------------------
@dataclass
class CalibrationConfig:
    """What a component's calibration runs: factor table, steps, target and the rig."""

    component: str
    factors: pd.DataFrame            # name, unit, low, high, pair, parameter, level_source
    steps: dict[str, float]          # actual step per factor
    step_sources: dict[str, str]
    target_deg: float | None
    target_source: str
    simulator: PileSimulator
    options: dict                    # alpha, n_steps, max_steps, extend_by, max_moving, replicates, ...
    notes: list[str]
    measured_ranges: dict            # parameter -> pair -> [low, high] (card [measured_range.*])
    paper_values: dict               # pair -> parameter -> value (card's base contact set)
    sources: list[str]               # config files read, in order
    paper_moved: list[str] = field(default_factory=list)  # factors the paper's ascent moved (Table 10)

    def factor_targets(self) -> tuple[FactorTarget, ...]:
        return self.simulator.factors

    def factor_table(self) -> pd.DataFrame:
        """The doe factor table (name, unit, low, high)."""
        return self.factors[["name", "unit", "low", "high"]].reset_index(drop=True)


OPTION_DEFAULTS = {"alpha": 0.05, "replicates": 1, "verification_replicates": 3, "n_steps": 5, "max_steps": 24,
                   "extend_by": 2, "max_moving": 3, "rule": "nearest_centre", "seed": 0, "pb_runs": None,
                   "response": "angle_of_repose_deg", "moving": None, "second_leg": True,
                   "verification_tolerance": 1.0, "refine_rounds": 1}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k not in ("labels",):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _plain(entry):
    """{value = x, source = ...} -> x; anything else unchanged."""
    return entry["value"] if isinstance(entry, dict) and "value" in entry else entry


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise ValueError(f"calibration config {path} does not exist")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"calibration config {path} is not valid TOML: {err}") from None


def _card_value(card: dict, dotted: str, where: str):
    node = card
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            raise ValueError(f"{where}: the material card has no entry {dotted!r}")
        node = node[key]
    return _plain(node)


def _resolve_path(text: str, relative_to: Path) -> Path:
    p = Path(text)
    if p.is_absolute():
        return p
    for base in (relative_to, ASSETS_DIR):
        if (base / p).exists():
            return base / p
    return ASSETS_DIR / p


def paper_table07() -> dict[str, tuple[float, float, str]]:
    """Table 7 as printed: letter -> (low, high, printed name)."""
    out = {}
    with open(PAPER_DIR / "table07_pb_factor_levels.csv", encoding="utf-8", newline="") as f:
        for row in csv.DictReader(f):
            m = re.match(r"\s*(.*?)\s*\(([A-Z])\)\s*$", row["Parameters"])
            if m is None:
                raise ValueError(f"Table 7 row {row['Parameters']!r}: expected a name ending in '(letter)'")
            out[m.group(2)] = (float(row["Low level(-1)"]), float(row["High level(+1)"]), m.group(1))
    return out


def paper_table10_steps() -> dict[str, float]:
    """The constant step of each printed column of Table 10 (its C, D, E labels)."""
    t = pd.read_csv(PAPER_DIR / "table10_steepest_ascent.csv", dtype=str, encoding="utf-8")
    out = {}
    for col in ("C", "D", "E"):
        v = t[col].str.replace("−", "-").astype(float).to_numpy()
        d = np.round(np.diff(v), 12)
        if not np.allclose(d, d[0], atol=1e-9):
            raise ValueError(f"Table 10 column {col} does not move in equal steps: {v.tolist()}")
        out[col] = float(abs(d[0]))
    return out


def _size_law(entry: dict, card_table: dict, where: str):
    from shapes import SizeDistribution

    law = str(entry.get("law", "fixed"))
    mm = 1e-3

    def card(key, index):
        v = _card_value(card_table, entry[key], where)
        return float(v[index] if isinstance(v, list) else v) * mm

    def get(key):
        if f"{key}_mm" in entry:
            return float(entry[f"{key}_mm"]) * mm
        if f"{key}_card_key" in entry:
            return card(f"{key}_card_key", 1 if key == "high" else 0)
        if key in ("low", "high") and "range_card_key" in entry:
            return card("range_card_key", 0 if key == "low" else 1)
        return None

    if law == "fixed":
        mean = get("mean")
        if mean is None:
            raise ValueError(f"{where}: a fixed size needs mean_mm or mean_card_key")
        return SizeDistribution("fixed", mean_m=mean)
    if law == "uniform":
        low, high = get("low"), get("high")
        if low is None or high is None:
            raise ValueError(f"{where}: a uniform size needs low/high (low_mm, high_mm, *_card_key or range_card_key)")
        return SizeDistribution("uniform", low_m=low, high_m=high)
    if law == "normal":
        mean, sd, low, high = get("mean"), get("sd"), get("low"), get("high")
        return SizeDistribution("normal", mean_m=mean, sd_m=sd or 0.0, low_m=low or 0.0,
                                high_m=high if high is not None else np.inf)
    raise ValueError(f"{where}: size law {law!r} unknown; use fixed, uniform or normal")


def _mixture_spec(pour: dict, card: dict, card_path: Path, where: str):
    from shapes import MixtureSpec, load_shape_data, measured_ranges_uniform

    fractions = {k: float(v) for k, v in pour.get("component_fractions", {}).items() if k != "source"}
    if not fractions:
        raise ValueError(f"{where}: [pour] needs component_fractions, e.g. {{ cluster = 1.0 }}")
    kinds = {k: float(v) for k, v in pour.get("cluster_kind_fractions", {}).items() if k != "source"}
    defaults = measured_ranges_uniform(load_shape_data(material_path=card_path))
    laws = {}
    for name in ("cluster_size", "stalk_length", "stalk_diameter", "seed_diameter"):
        laws[name] = _size_law(pour[name], card, f"{where} [pour].{name}") if name in pour else defaults.get(name)
    if "cluster" in fractions and not kinds:
        raise ValueError(f"{where}: a pour with clusters needs cluster_kind_fractions")
    return MixtureSpec(component_fractions=fractions,
                       cluster_kind_fractions=kinds or {"spheroid": 1.0},
                       cluster_size=laws["cluster_size"], stalk_length=laws["stalk_length"],
                       stalk_diameter=laws["stalk_diameter"], seed_diameter=laws["seed_diameter"],
                       stalk_aspect_step=float(_plain(pour.get("stalk_aspect_step", 1.0))))


def default_config_path(component: str) -> Path:
    if component not in COMPONENTS:
        raise ValueError(f"component {component!r} unknown; choose one of {', '.join(COMPONENTS)}")
    return CONFIG_DIR / f"{component}.toml"


def load_calibration_config(component: str, config_path: str | Path | None = None,
                            overrides: Mapping | None = None) -> CalibrationConfig:
    """The component's default (assets/calibration/<component>.toml), with the user's TOML file
    and then `overrides` (same layout, e.g. {"calibration": {"n_particles": 600}}) laid over it.

    A factor in the user's [factors] replaces or adds one of that name; [factors].only = [...]
    keeps a subset. Levels: explicit low/high, else the file's `levels` source
    ("paper_table07" or "measured_range"). Steps: [steps].values, else the `source`
    ("paper_table10" through `labels`, used for factors at their Table 7 levels, or "quarter_range");
    `others` for the rest."""
    default_path = default_config_path(component)
    raw = _read_toml(default_path)
    sources = [str(default_path)]
    if config_path is not None:
        user = _read_toml(Path(config_path))
        declared = user.get("calibration", {}).get("component")
        if declared is not None and declared != component:
            raise ValueError(f"{config_path} is a {declared!r} configuration, but --component is {component!r}")
        raw = _merge(raw, user)
        sources.append(str(config_path))
    if overrides:
        raw = _merge(raw, dict(overrides))
        sources.append("overrides")
    cal = raw.get("calibration", {})
    notes: list[str] = []
    here = Path(config_path).parent if config_path is not None else CONFIG_DIR

    card_path = _resolve_path(str(_plain(cal.get("material_card", "materials/longgu31.toml"))), here)
    card = load_card_table(card_path)
    contact_set = str(cal.get("contact_set", "calibrated"))

    # target --------------------------------------------------------------------------------
    target_entry = cal.get("target", {})
    target, target_source = None, ""
    if isinstance(target_entry, (int, float)):
        target, target_source = float(target_entry), "given in the configuration"
    elif isinstance(target_entry, dict):
        target_source = str(target_entry.get("source", ""))
        if "value" in target_entry:
            target = float(target_entry["value"])
        elif "card_key" in target_entry:
            target = float(_card_value(card, target_entry["card_key"], "[calibration].target"))
            target_source = f"material card {target_entry['card_key']}: {target_source}".rstrip(": ")

    # factors -------------------------------------------------------------------------------
    fsec = dict(raw.get("factors", {}))
    levels_source = str(fsec.pop("levels", "explicit"))
    only = fsec.pop("only", None)
    entries = {k: v for k, v in fsec.items() if isinstance(v, dict)}
    if only is not None:
        missing = [n for n in only if n not in entries]
        if missing:
            raise ValueError(f"[factors].only names {missing}, not among the factors {list(entries)}")
        entries = {k: entries[k] for k in only}
    if not entries:
        raise ValueError("the configuration has no factors; add [factors] entries NAME = { pair = ..., parameter = ... }")
    table07 = paper_table07() if levels_source == "paper_table07" else {}
    ranges = card.get("measured_range", {})
    rows, targets = [], []
    for name, e in entries.items():
        if "pair" not in e or "parameter" not in e:
            raise ValueError(f"factor {name}: give pair (e.g. 'seed-steel') and parameter (e.g. 'rolling_friction')")
        a, b, parameter = parse_pair_parameter(f"{e['pair']}.{e['parameter']}")
        targets.append(FactorTarget(name, a, b, parameter))
        if "low" in e and "high" in e:
            low, high, src = float(e["low"]), float(e["high"]), str(e.get("source", "given in the configuration"))
        elif levels_source == "paper_table07":
            if name not in table07:
                raise ValueError(f"factor {name}: Table 7 has factors {sorted(table07)}; give low and high for others")
            low, high, printed = table07[name]
            src = f"Table 7 ({printed})"
        elif levels_source == "measured_range":
            rng = _measured(ranges, parameter, a, b)
            if rng is None:
                raise ValueError(f"factor {name}: the material card has no measured range for {a}-{b}.{parameter}; "
                                 "give low and high")
            low, high = rng
            src = f"measured range, {ranges.get(parameter, {}).get('source', 'material card')}"
        else:
            raise ValueError(f"factor {name}: no low/high and [factors].levels is {levels_source!r}; use "
                             "'paper_table07', 'measured_range' or give low and high")
        rows.append({"name": name, "unit": "1", "low": low, "high": high, "pair": f"{a}-{b}",
                     "parameter": parameter, "level_source": src})
    factors = pd.DataFrame(rows)
    if levels_source == "measured_range":
        notes.append(f"factor levels are the ends of the measured ranges of Tables 2-5 (the paper prints no "
                     f"{component} design): " + ", ".join(f"{r['name']} = {r['pair']}.{r['parameter']} "
                                                         f"{r['low']:g}-{r['high']:g}" for r in rows))

    # steps ---------------------------------------------------------------------------------
    ssec = raw.get("steps", {})
    step_source = str(ssec.get("source", "quarter_range"))
    explicit = {k: float(v) for k, v in ssec.get("values", {}).items()}
    steps, step_sources = {}, {}
    paper, paper_path = {}, {}
    if step_source == "paper_table10":
        labels = {k: v for k, v in ssec.get("labels", {}).items() if k != "source"}
        printed = paper_table10_steps()
        for label, factor in labels.items():
            if label not in printed:
                raise ValueError(f"[steps].labels: Table 10 has columns {sorted(printed)}, not {label!r}")
            paper[str(factor)] = (printed[label], label)
            paper_path[label] = str(factor)
    elif step_source != "quarter_range":
        raise ValueError(f"[steps].source {step_source!r} unknown; use 'paper_table10' or 'quarter_range'")
    others = str(ssec.get("others", "quarter_range"))
    if others != "quarter_range":
        raise ValueError(f"[steps].others {others!r} unknown; use 'quarter_range'")
    for r in rows:
        n = r["name"]
        if n in explicit:
            steps[n], step_sources[n] = explicit[n], "given in the configuration"
        elif n in paper and r["level_source"].startswith("Table 7"):  # the paper's step fits the paper's range
            steps[n], step_sources[n] = paper[n][0], f"Table 10 column {paper[n][1]} (the paper's label for {n})"
        else:
            steps[n] = float(np.round((r["high"] - r["low"]) / 4.0, 12))
            step_sources[n] = "a quarter of the factor's range"
        if not steps[n] > 0:
            raise ValueError(f"factor {n}: step {steps[n]} must be > 0")

    # options -------------------------------------------------------------------------------
    options = {}
    for k, default in OPTION_DEFAULTS.items():
        options[k] = _plain(cal.get(k, default))
    for k in ("replicates", "verification_replicates", "n_steps", "max_steps", "extend_by", "max_moving", "seed",
              "refine_rounds"):
        options[k] = int(options[k])
    options["verification_tolerance"] = float(options["verification_tolerance"])
    if not options["verification_tolerance"] > 0 or options["refine_rounds"] < 0:
        raise ValueError(f"need verification_tolerance > 0 (degrees) and refine_rounds >= 0, got "
                         f"{options['verification_tolerance']} and {options['refine_rounds']}")
    if not isinstance(options["second_leg"], bool):
        raise ValueError(f"second_leg must be true or false, got {options['second_leg']!r}")
    if options["pb_runs"] is not None:
        options["pb_runs"] = int(options["pb_runs"])
    if options["moving"] is not None:  # checked now, not after the screening's piles
        if isinstance(options["moving"], str) or not options["moving"]:
            raise ValueError(f"moving must be a list of factor names, got {options['moving']!r}")
        options["moving"] = [str(m) for m in options["moving"]]
        unknown = [m for m in options["moving"] if m not in set(factors["name"])]
        if unknown:
            raise ValueError(f"moving names {unknown}, not among the factors {list(factors['name'])}")
    if options["response"] not in ANGLE_RESPONSES:  # checked now, not after the screening's piles
        raise ValueError(f"response {options['response']!r} is not a pile angle: choose one of {list(ANGLE_RESPONSES)}")
    if options["n_steps"] < 2 or options["max_steps"] < options["n_steps"] or options["extend_by"] < 1:
        raise ValueError("need n_steps >= 2, max_steps >= n_steps and extend_by >= 1")

    # the rig -------------------------------------------------------------------------------
    try:
        geometry = geometry_from_table(raw.get("geometry", {}))
    except (TypeError, ValueError) as err:
        raise ValueError(f"[geometry]: {err}") from None
    fixed = []
    for key, value in raw.get("fixed", {}).items():
        a, b, parameter = parse_pair_parameter(key)
        fixed.append((a, b, parameter, float(_plain(value))))
    base_cards = [_resolve_path(str(p), here) for p in cal.get("base_cards", [])]
    for extra in base_cards:  # later cards override pairs of earlier ones
        ms = load_material_card(extra, contact_set)
        # a card written by a calibration names the pairs it calibrated; take only those from it
        calibrated = load_card_table(extra).get("calibration", {}).get("calibrated_pairs")
        chosen = None if calibrated is None else {pair_key(*k.split("-")) for k in calibrated}
        for (a, b), p in ms.pairs.items():
            if chosen is not None and pair_key(a, b) not in chosen:
                continue
            for parameter in PAIR_PARAMETERS:
                fixed.append((a, b, parameter, float(getattr(p, parameter))))
        notes.append(f"pairs {'all' if chosen is None else sorted('-'.join(k) for k in chosen)} taken from {extra}")
    mixture = None
    if component != "seed":
        if "pour" not in raw:
            raise ValueError(f"a {component} calibration needs a [pour] section (what is poured)")
        mixture = _mixture_spec(raw["pour"], card, card_path, f"{component} [pour]")
        pour_sources = [f"{k}: {v.get('source')}" for k, v in raw["pour"].items() if isinstance(v, dict) and v.get("source")]
        notes.append("pour: " + "; ".join(pour_sources))
    simulator = PileSimulator(
        component=component, factors=tuple(targets), n_particles=int(_plain(cal.get("n_particles", 3000))),
        card_path=str(card_path), contact_set=contact_set, fixed=tuple(fixed), geometry=geometry,
        rolling=str(cal.get("rolling", "edem")), dt_fraction=float(_plain(cal.get("dt_fraction", DEFAULT_DT_FRACTION))),
        force_velocity=str(cal.get("force_velocity", ContactModel.force_velocity)),
        radius_sd_m=float(_plain(cal.get("radius_sd_mm", 0.0))) * 1e-3, mixture=mixture,
        threads=int(cal["threads"]) if "threads" in cal else 1)
    if target is None:
        notes.append(f"no target angle: {target_source or 'none given'}")
    base = load_material_card(card_path, contact_set)
    # under either order of the pair's names: a factor may name it "seed-cluster" where the card holds "cluster-seed"
    paper_values = {f"{x}-{y}": {p: float(getattr(v, p)) for p in PAIR_PARAMETERS}
                    for (a, b), v in base.pairs.items() for x, y in ((a, b), (b, a))}
    return CalibrationConfig(component=component, factors=factors, steps=steps, step_sources=step_sources,
                             target_deg=target, target_source=target_source, simulator=simulator, options=options,
                             notes=notes, measured_ranges={k: v for k, v in ranges.items()},
                             paper_values=paper_values, sources=sources,
                             paper_moved=[str(v) for v in paper_path.values()])


def _measured(ranges: dict, parameter: str, a: str, b: str):
    table = ranges.get(parameter, {})
    for key in (f"{a}-{b}", f"{b}-{a}"):
        if key in table and isinstance(table[key], list):
            return float(table[key][0]), float(table[key][1])
    return None


# --------------------------------------------------------------------------------------------
# flags and the calibrated card
# --------------------------------------------------------------------------------------------
def range_flags(values: Mapping[str, float], factors: pd.DataFrame, measured_ranges: dict,
                roles: Mapping[str, str] | None = None) -> pd.DataFrame:
    """One row per factor: its calibrated value against the screening range and the measured
    range of Tables 2-5. `status` is inside / below / above / no measured range."""
    rows = []
    for r in factors.itertuples(index=False):
        if r.name not in values:
            raise ValueError(f"no calibrated value for factor {r.name}")
        v = float(values[r.name])
        a, b = r.pair.split("-")
        rng = _measured(measured_ranges, r.parameter, a, b)
        if rng is None:
            status, lo, hi = "no measured range", np.nan, np.nan
        else:
            lo, hi = rng
            status = "below" if v < lo - 1e-12 else "above" if v > hi + 1e-12 else "inside"
        rows.append({"name": r.name, "pair": r.pair, "parameter": r.parameter, "role": (roles or {}).get(r.name, ""),
                     "value": v, "screening_low": float(r.low), "screening_high": float(r.high),
                     "outside_screening": bool(v < r.low - 1e-12 or v > r.high + 1e-12),
                     "measured_low": lo, "measured_high": hi, "status": status,
                     "flag": status in ("below", "above")})
    return pd.DataFrame(rows)


def calibrated_pairs(materials: MaterialSet) -> dict[str, dict[str, float]]:
    """Every pair of a material set as {"a-b": {parameter: value}}: pass the set the verification
    piles ran with (PileSimulator.materials(values)), so the card holds exactly what was verified."""
    return {f"{a}-{b}": {p: float(getattr(v, p)) for p in PAIR_PARAMETERS} for (a, b), v in materials.pairs.items()}


def calibrated_card(base_card_path: str | Path, pairs: Mapping[str, Mapping[str, float]], calibration: dict,
                    contact_set: str = "calibrated", source: str = "") -> dict:
    """The base card (materials, shapes, measured data) with [contact_set] replaced by `pairs` and
    a [calibration] table (what was run, verification, flags, tables). The base card's own pair
    values move to [paper_calibrated] so a reader can compare."""
    card = load_card_table(base_card_path)
    out = {k: v for k, v in card.items() if k not in (contact_set, "calibration")}
    out["meta"] = dict(card.get("meta", {}))
    out["meta"]["calibrated_by"] = source
    old = card.get(contact_set, {})
    out[f"base_{contact_set}"] = old
    table = {"source": source}
    for key, values in pairs.items():
        table[key] = {p: float(values[p]) for p in PAIR_PARAMETERS}
    out[contact_set] = table
    out["calibration"] = calibration
    return out


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k) -> str:
    k = str(k)
    return k if _BARE.match(k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if v is None:
        return '""'
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v), ensure_ascii=False)


def _section(v) -> bool:
    """A dict written as a [section] rather than inline: one holding dicts, long lists or many keys."""
    return isinstance(v, dict) and (len(v) > 6 or any(
        isinstance(x, dict) or (isinstance(x, (list, tuple)) and (len(x) > 8 or any(isinstance(y, (list, tuple)) for y in x)))
        for x in v.values()))


def card_toml(card: dict, header: str = "") -> str:
    """TOML text of a card: top-level dicts and dicts holding dicts become [sections]; small
    dicts of scalars stay inline ({ value = ..., source = ... }). tomllib reads it back equal."""
    out = [f"# {line}" if line else "#" for line in header.splitlines()]

    def emit(path, table):
        plain = [(k, v) for k, v in table.items() if not (isinstance(v, dict) and (len(path) == 0 or _section(v)))]
        subs = [(k, v) for k, v in table.items() if isinstance(v, dict) and (len(path) == 0 or _section(v))]
        if path and (plain or not subs):
            out.append("")
            out.append("[" + ".".join(_toml_key(p) for p in path) + "]")
        for k, v in plain:
            if isinstance(v, (list, tuple)) and v and all(isinstance(x, (list, tuple)) for x in v):
                out.append(f"{_toml_key(k)} = [")
                out.extend(f"  {_toml_value(x)}," for x in v)
                out.append("]")
            else:
                out.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            emit(path + [k], v)

    emit([], card)
    return "\n".join(out).strip("\n") + "\n"


def table_record(df: pd.DataFrame) -> dict:
    """A DataFrame as a TOML-friendly table: columns and rows (NaN stays nan)."""
    def cell(x):
        if isinstance(x, (np.integer,)):
            return int(x)
        if isinstance(x, (np.floating, float)):
            return float(x)
        if isinstance(x, (np.bool_, bool)):
            return bool(x)
        if x is None:
            return ""
        return x if isinstance(x, (int, str)) else str(x)
    return {"columns": [str(c) for c in df.columns],
            "rows": [[cell(x) for x in row] for row in df.itertuples(index=False)]}
