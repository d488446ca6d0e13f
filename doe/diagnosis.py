"""Diagnosis of the sim-to-real gap: where it lies, which candidate effect explains it, how far
it shrinks once that effect is added.

The statistics only: doe never runs DEM. The battery of virtual lab tests enters through an
injected `simulate(point) -> {response key: value}` (app/commands/diagnose.py joins it to
dem/rigs/battery.py), every run going through the run store so no DEM run is done twice.

Model. Around a centre theta0 of the baseline parameters (contact parameters), every response
of the battery is linear in the parameters and additive in one effect's strength phi:

    y(theta, phi) = y0 + J (theta - theta0) + d_k(phi),

J from one-sided finite differences with common random numbers (the same DEM seed as one of
the centre's replicates), or, where one run's DEM noise is as large as what a step moves (a
cluster pile), from a least-squares fit to a two-level Plackett-Burman design over the measured
ranges (design_thetas; the fit's lack of fit becomes the discrepancy below, and the error of
its fitted centre and slopes, which grows away from the centre, joins every row's variance at
the point where it is read: Surrogate.fit_cov); d_k through the
DEM runs at the effect's strengths, each at every seed of the centre (exact at them, quadratic
in between, with a leave-one-out sd of that interpolation). Each response has a DEM-noise sd from the replicates: the centre's for the
baseline, along the effect's curve its own (EffectCurve.dem_sd: the larger of the neighbouring
nodes', never below the centre's), since an effect can change the noise itself: a cohesive
column stands in one seed and falls in the next. Optional validation runs at parameter sets
spread over the calibration's region give each response a discrepancy sd, the linear part's
own error there (a silo flow that switches regime inside the measured ranges is not linear);
it joins every row's variance.
The measured ranges of the contact parameters (Tables 2-5) are data too: a pseudo-response
"measured_range.<parameter>" = theta_j, with the range read as a 95% interval (sd = half width / 2).

1. Calibrate: weighted least squares of the baseline parameters on the calibration tests only,
   with a weak prior (sd = the measured range's full width, or 10 steps) that keeps unidentified
   directions at the centre. Where a design fitted the surrogate, rows share noise (the readings
   of one pile; the fit error of one set of runs, which grows away from the centre): the
   calibration is then generalised least squares over the rows' full covariance, taken at the
   point it reaches. The acceptable set is the Gaussian posterior (theta_hat, cov).
2. Where: predict every held-out response over that set (variance J cov J' + measurement +
   surrogate noise), standardized residuals z; the gate is a chi-square test of the held-out
   residuals with their full covariance (with a design, what they share with the calibration's
   rows too) and of the calibration misfit (alpha split between them),
   so "no detectable gap" is an answer.
3. Which: per candidate, the share of the held-out residual along the part of its signature that
   re-tuning the baseline cannot produce (signature with the column space of J projected out);
   then a refit of theta + phi (phi profiled on a grid) on every measured row, scored by the
   drop in deviance (chi-square + prior + the log of each row's variance, which changes with
   the DEM noise at phi) from the baseline refit less ln(n) for the extra
   parameter (BIC), with a 95% profile interval for the strength. (A leave-one-family-out
   score was tried first: it cannot credit an effect whose signature sits in one test family,
   e.g. air drag in the free-fall time, so it is not used.)
   Candidates within 2 of the best score are ties, with the battery response that separates
   them most; "unexplained" when no candidate beats the baseline or the refit still fails the gate.
   That gate (chi-square of every measured row at the refit point, alpha / 2) includes the
   surrogate's own interpolation error along the effect's curve at the refit strength,
   estimated by leave-one-out on the strength grid (EffectCurve); the fit and the score do not.
4. How far: RMS of held-out z before (baseline calibrated on the calibration tests) and after
   (the effect at its refit strength, the baseline parameters again calibrated on the
   calibration tests only, held-out rows predicted, z with the baseline's DEM noise so that
   the shrink is the mean's and not a wider spread's), and the fraction it shrinks, over all
   held-out rows and over the gap (held-out rows the baseline misses by >= 2 sd); the DEM
   confirmation at the refit point is app/gap.py's.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from doe.plackett_burman import GENERATOR_ROWS, plackett_burman_matrix
from doe.runner import Guarded, RunFailure, Timed, stage_failure
from doe.runstore import RunStore, run_key

RANGE_TEST = "measured_range"
TIE_MARGIN = 2.0     # deviance units: "not worth more than a bare mention" (Kass & Raftery 1995)
PROFILE_CHI2 = 3.841  # 95% profile-likelihood interval of one parameter


def key_test(key: str) -> str:
    """The test a "test.response" key belongs to (a bare test name is its own)."""
    return key.split(".", 1)[0]


# --------------------------------------------------------------------------------------------
# what is diagnosed
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A baseline parameter the calibration may re-tune (e.g. 'seed-steel.static_friction')."""

    name: str
    nominal: float
    step: float
    measured_range: tuple[float, float] | None = None

    def __post_init__(self):
        if not (self.step != 0 and math.isfinite(self.step) and math.isfinite(self.nominal)):
            raise ValueError(f"parameter {self.name}: give a finite nominal value and a non-zero step")
        if self.measured_range is not None and not self.measured_range[0] < self.measured_range[1]:
            raise ValueError(f"parameter {self.name}: measured range {self.measured_range} must be (low, high)")

    @property
    def prior_sd(self) -> float:
        if self.measured_range is not None:
            return float(self.measured_range[1] - self.measured_range[0])
        return 10.0 * abs(self.step)


@dataclass(frozen=True)
class Candidate:
    """A candidate effect: its off value and the strengths simulated to learn its signature."""

    name: str
    off: float
    strengths: tuple[float, ...]
    discrete: bool = False
    # the values the effect's parameter can take at all: the profile's reach beyond the farthest
    # simulated strength stops there (a cluster modulus factor of 0.1 must not reach below 0)
    bounds: tuple[float, float] = (-np.inf, np.inf)

    def __post_init__(self):
        if not self.strengths or any(s == self.off for s in self.strengths):
            raise ValueError(f"candidate {self.name}: give one or more strengths different from off = {self.off}")

    def grid(self, n: int = 61) -> np.ndarray:
        if self.discrete:
            return np.array([self.off, *self.strengths])
        far = max(self.strengths, key=lambda s: abs(s - self.off))
        end = float(np.clip(self.off + 1.25 * (far - self.off), *self.bounds))
        return np.linspace(self.off, end, n)


# --------------------------------------------------------------------------------------------
# the surrogate
# --------------------------------------------------------------------------------------------
def _interpolate(s: np.ndarray, d: np.ndarray, phi: float) -> np.ndarray:
    """The curve's rule between nodes s (off first, delta d): linear through the off value with
    one simulated strength, else a quadratic through the three nodes nearest phi (Lagrange),
    on either side of it."""
    if len(s) == 2:
        return d[1] * (phi - s[0]) / (s[1] - s[0])
    idx = np.argsort(np.abs(s - phi))[:3]
    xs, ys = s[idx], d[idx]
    out = np.zeros(d.shape[1])
    for a in range(3):
        w = 1.0
        for b in range(3):
            if b != a:
                w *= (phi - xs[b]) / (xs[a] - xs[b])
        out += w * ys[a]
    return out


@dataclass
class EffectCurve:
    """An effect's response change along its strength: exact at the simulated strengths,
    interpolated in between (`_interpolate`), with the interpolation's own error estimated by
    leave-one-out on the strength grid.

    Leave-one-out: each simulated strength k (the off value is exact, delta 0, and never left
    out) is predicted by the same rule from the others, error loo_error[k] per response. A
    dropped node is interpolated across twice the grid's spacing, so for a smooth curve this
    over-estimates the error between the nodes actually used (a conservative bound); for a
    curve that jumps between two strengths it is what keeps the surrogate honest, since the
    quadratic through the nodes knows nothing of the jump."""

    off: float
    strengths: np.ndarray   # (m,) the off value first, then the simulated strengths by distance from it
    delta: np.ndarray       # (m, n_keys): response change from the baseline, 0 at off
    # (m, n_keys): the DEM replicate sd at each node, row 0 the centre's; None: the centre's
    # noise all along (a curve simulated at one seed knows no other)
    noise_sd: np.ndarray | None = None
    loo_error: np.ndarray = field(init=False, repr=False)  # (m, n_keys): row 0 (off) is 0

    def __post_init__(self):
        # from delta, so pseudo-responses padded with zeros (Surrogate.with_ranges) get 0 too
        s, d = np.asarray(self.strengths, dtype=float), np.asarray(self.delta, dtype=float)
        if self.noise_sd is not None and np.shape(self.noise_sd) != d.shape:
            raise ValueError(f"an effect curve's noise_sd has shape {np.shape(self.noise_sd)}, its delta {d.shape}")
        self.loo_error = np.zeros_like(d)
        if len(s) > 2:
            for k in range(1, len(s)):
                keep = np.arange(len(s)) != k
                self.loo_error[k] = _interpolate(s[keep], d[keep], s[k]) - d[k]

    @property
    def loo_available(self) -> bool:
        """False with one simulated strength: nothing to leave out, interpolation_sd is 0."""
        return len(self.strengths) > 2

    def _hit(self, phi: float) -> np.ndarray:
        return np.flatnonzero(np.isclose(self.strengths, phi, rtol=0, atol=1e-12 * max(1.0, abs(phi))))

    def __call__(self, phi: float) -> np.ndarray:
        hit = self._hit(phi)
        if hit.size:
            return self.delta[hit[0]]
        return _interpolate(self.strengths, self.delta, phi)

    def dem_sd(self, phi: float) -> np.ndarray | None:
        """Per response, the DEM replicate sd of the model at strength phi (None without
        replicates: the caller keeps the centre's).

        Between two neighbouring nodes (the off node, the centre, among them) the larger of
        their sds: a response that is bistable at either end (a column that stands in one seed
        and falls in the next) may be bistable anywhere in between, and with a few seeds a
        node's own sd can come out near 0 by chance where the truth is bistable. At a node the
        largest of it and its two neighbours; beyond the farthest node its interval's; at the
        off value the centre's (the model is the baseline there). Never below the centre's: an
        sd from three seeds is uncertain by a factor of two either way, so only the rise an
        effect brings is taken from its nodes, and a quieter node is read as the centre's."""
        if self.noise_sd is None:
            return None
        hit = self._hit(phi)
        if hit.size and hit[0] == 0:  # strengths[0] is the off value
            return np.asarray(self.noise_sd[0], dtype=float)
        order = np.argsort(self.strengths)
        xs, sd = np.asarray(self.strengths, dtype=float)[order], np.asarray(self.noise_sd, dtype=float)[order]
        lo = int(np.clip(np.searchsorted(xs, phi, side="right") - 1, 0, len(xs) - 2))
        hi = int(np.clip(np.searchsorted(xs, phi, side="left"), 1, len(xs) - 1))
        return np.maximum(sd[min(lo, hi - 1):max(hi, lo + 1) + 1].max(axis=0), self.noise_sd[0])

    def interpolation_sd(self, phi: float) -> np.ndarray:
        """Per response, the sd of the curve's interpolation error at phi: 0 at a simulated
        strength; inside the simulated span the RMS of the interior nodes' leave-one-out errors
        (interior: neither off nor the farthest); beyond it the farthest node's, which is
        itself an extrapolation from the others."""
        e = self.loo_error
        if not self.loo_available or self._hit(phi).size:
            return np.zeros(e.shape[1])
        s = self.strengths
        if s.min() <= phi <= s.max():  # with loo_available there is at least one interior node
            return np.sqrt(np.mean(e[1:-1] ** 2, axis=0))
        return np.abs(e[-1])


@dataclass
class Surrogate:
    keys: list[str]                 # "test.response", the battery's order
    parameters: list[Parameter]
    y0: np.ndarray                  # centre responses (mean of replicates)
    J: np.ndarray                   # (n_keys, n_params)
    noise_sd: np.ndarray            # DEM replicate sd per response (0 where deterministic)
    effects: dict[str, EffectCurve] = field(default_factory=dict)
    candidates: dict[str, Candidate] = field(default_factory=dict)
    bounds: np.ndarray | None = None  # (n_keys, 2): what each rig can read; predictions are clipped to it
    # (n_keys,) the linear part's own error over the parameters' region, from validation runs
    # (build_surrogate); 0 without them
    discrepancy_sd: np.ndarray | None = None
    # (n_keys, n_params) the sensitivities' standard errors where a design fit them (build_surrogate
    # with design_runs), else None: finite-difference steps give no error of their own
    J_se: np.ndarray | None = None
    # where a design fitted the linear part (_design_fit): per response the map from the design's
    # runs to [centre, slopes] (n_keys, 1 + n_params, n_runs), and the runs' residual covariance
    # between responses (n_keys, n_keys); together they give fit_cov. None from steps
    design_map: np.ndarray | None = None
    design_cov: np.ndarray | None = None
    # per response, the simulation it is read from (readings of one pile share its noise:
    # Problem.same_pile_cov); None: each test one pile
    piles: list[str] | None = None

    def __post_init__(self):
        if self.discrepancy_sd is None:
            self.discrepancy_sd = np.zeros(len(self.keys))
        if self.piles is None:
            self.piles = [key_test(k) for k in self.keys]

    @property
    def theta0(self) -> np.ndarray:
        return np.array([p.nominal for p in self.parameters])

    def with_ranges(self) -> "Surrogate":
        """The measured ranges appended as pseudo-responses theta_j (noise-free, linear)."""
        ranged = [j for j, p in enumerate(self.parameters) if p.measured_range is not None]
        if not ranged or any(k.startswith(RANGE_TEST + ".") for k in self.keys):
            return self
        keys = self.keys + [f"{RANGE_TEST}.{self.parameters[j].name}" for j in ranged]
        rows = np.zeros((len(ranged), len(self.parameters)))
        rows[np.arange(len(ranged)), ranged] = 1.0
        pad = lambda a: None if a is None else np.hstack([a, np.zeros((len(a), len(ranged)))])  # noqa: E731
        effects = {n: EffectCurve(c.off, c.strengths, pad(c.delta), pad(c.noise_sd)) for n, c in self.effects.items()}
        bounds = None if self.bounds is None else np.vstack([self.bounds, np.tile([-np.inf, np.inf], (len(ranged), 1))])
        n = len(ranged)
        # a parameter is its own range row: no fit error, no noise
        design_map = None if self.design_map is None else \
            np.concatenate([self.design_map, np.zeros((n,) + self.design_map.shape[1:])])
        design_cov = None if self.design_cov is None else np.pad(self.design_cov, ((0, n), (0, n)))
        return Surrogate(keys, self.parameters, np.r_[self.y0, self.theta0[ranged]], np.vstack([self.J, rows]),
                         np.r_[self.noise_sd, np.zeros(n)], effects, dict(self.candidates), bounds,
                         np.r_[self.discrepancy_sd, np.zeros(n)],
                         None if self.J_se is None else np.vstack([self.J_se, np.zeros_like(rows)]),
                         design_map, design_cov, self.piles + keys[len(self.keys):])

    def predict(self, theta: np.ndarray, effect: str | None = None, strength: float | None = None) -> np.ndarray:
        y = self.y0 + self.J @ (np.asarray(theta, dtype=float) - self.theta0)
        if effect is not None:
            y = y + self.effects[effect](strength)
        # a response at a rig's limit stays there (an incline that reached its 90 deg stop), where
        # the linear and quadratic terms would carry it past
        return y if self.bounds is None else np.clip(y, self.bounds[:, 0], self.bounds[:, 1])

    def fit_cov(self, theta: np.ndarray | None = None) -> np.ndarray:
        """(n_keys, n_keys) covariance of the linear part's prediction at `theta` (default: the
        centre) from the error of its fitted coefficients: a design's centre and slopes are
        estimates, and their error grows with the distance from the centre, as
        [1, dtheta] Cov [1, dtheta]'. Each prediction is a weighted sum of the design's runs
        (weights w_i(theta) = map_i' [1, dtheta]), so two responses' errors covary as
        cov_ik sum_r w_ir w_kr. Zero from finite-difference steps, which give no error of their own."""
        n = len(self.keys)
        if self.design_map is None:
            return np.zeros((n, n))
        w = self._design_weights(theta)
        return self.design_cov * (w @ w.T)

    def _design_weights(self, theta: np.ndarray | None) -> np.ndarray:
        """(n_keys, n_runs) each prediction at `theta` as a weighted sum of the design's runs."""
        d = np.zeros(len(self.parameters)) if theta is None else np.asarray(theta, dtype=float) - self.theta0
        return np.einsum("kpr,p->kr", self.design_map, np.r_[1.0, d])

    def fit_var(self, theta: np.ndarray | None = None) -> np.ndarray:
        """(n_keys,) the diagonal of fit_cov, without building the matrix (zero from steps)."""
        if self.design_map is None:
            return np.zeros(len(self.keys))
        return np.diag(self.design_cov) * np.sum(self._design_weights(theta) ** 2, axis=1)

    def dem_sd(self, effect: str | None = None, strength: float | None = None) -> np.ndarray:
        """Per response, the DEM replicate sd of the model with `effect` at `strength` (the
        centre's without an effect, or where the curve has no replicates)."""
        if effect is None:
            return self.noise_sd
        sd = self.effects[effect].dem_sd(strength)
        return self.noise_sd if sd is None else sd

    def model_var(self, effect: str | None = None, strength: float | None = None) -> np.ndarray:
        """Per response, the model's own variance at a point: its DEM noise (dem_sd) and the
        linear part's discrepancy."""
        return self.dem_sd(effect, strength) ** 2 + self.discrepancy_sd ** 2

    def interpolation_sd(self, effect: str, strength: float) -> np.ndarray:
        """Per response, the sd of the effect curve's interpolation error at `strength`
        (EffectCurve.interpolation_sd); 0 for a switch, which is read only at its simulated values."""
        c = self.candidates.get(effect)
        if c is not None and c.discrete:
            return np.zeros(len(self.keys))
        return self.effects[effect].interpolation_sd(strength)

    def to_frame(self) -> pd.DataFrame:
        out = pd.DataFrame({"key": self.keys, "centre": self.y0, "dem_sd": self.noise_sd,
                            "discrepancy_sd": self.discrepancy_sd})
        for j, p in enumerate(self.parameters):
            out[f"d/d {p.name}"] = self.J[:, j]
            if self.J_se is not None:
                out[f"se d/d {p.name}"] = self.J_se[:, j]
        for name, c in self.effects.items():
            for k, (s, d) in enumerate(zip(c.strengths[1:], c.delta[1:]), start=1):
                out[f"{name}={s:g}"] = d
                if c.noise_sd is not None:
                    out[f"{name}={s:g} dem_sd"] = c.noise_sd[k]
        return out


def point(theta: Mapping[str, float], seed: int, effect: str | None = None, strength: float | None = None) -> dict:
    """One DEM battery run the surrogate needs: parameter values, an optional effect, a seed."""
    return {"theta": {k: float(v) for k, v in theta.items()}, "effect": effect or "",
            "strength": float(strength) if effect else 0.0, "seed": int(seed)}


def _point_inputs(p: dict) -> dict:
    inputs = dict(p["theta"])
    if p["effect"]:
        inputs[f"effect:{p['effect']}"] = p["strength"]
    return inputs


def evaluate(points: Sequence[dict], simulate: Callable[[dict], dict], store: RunStore | None = None,
             stage: str = "diagnosis", executor=None, progress: Callable[[str], None] | None = None) -> list[dict]:
    """Responses of every point, from the store where it has them, else simulated (and stored
    as each completes)."""
    results: list[dict | None] = [None] * len(points)
    todo = []
    for i, p in enumerate(points):
        cached = store.get(run_key(stage, _point_inputs(p), p["seed"])) if store is not None else None
        if cached is not None:
            results[i] = cached
        else:
            todo.append(i)
    if progress and len(points):
        progress(f"{len(points) - len(todo)} of {len(points)} battery runs found in the store, {len(todo)} to simulate")
    if todo:
        from doe.executors import SerialExecutor
        ex = executor or SerialExecutor()
        failed = []
        for j, timed in ex.map_unordered(Guarded(Timed(simulate)), [points[i] for i in todo]):
            i = todo[j]
            if isinstance(timed, RunFailure):
                failed.append((i, timed))
                continue
            out, started, finished = timed
            results[i] = dict(out)
            if store is not None:
                store.commit_run(run_key(stage, _point_inputs(points[i]), points[i]["seed"]), stage,
                                 _point_inputs(points[i]), points[i]["seed"], out, started, finished)
            if progress:
                progress(f"battery run {todo.index(i) + 1}/{len(todo)} done ({points[i]['effect'] or 'baseline'})")
        if failed:
            raise stage_failure(stage, failed, done=sum(r is not None for r in results), total=len(points),
                                stored=store is not None)
    return results  # type: ignore[return-value]


VALIDATION_SEED = 100  # the validation runs' DEM seeds: VALIDATION_SEED + i, apart from the centre's


def validation_thetas(parameters: Sequence[Parameter], n: int) -> list[dict[str, float]]:
    """n parameter sets of a Latin hypercube (fixed random numbers) over each parameter's
    nominal +- half its measured half width (the 1-sd box of the range read as data), +- its
    step where it has no range: where the calibration puts the parameters, to check the
    linear part there."""
    if n <= 0:
        return []
    rng = np.random.default_rng(20261218)
    cols = []
    for p in parameters:
        half = 0.25 * (p.measured_range[1] - p.measured_range[0]) if p.measured_range else abs(p.step)
        u = (rng.permutation(n) + rng.uniform(size=n)) / n  # one point per stratum
        cols.append(p.nominal + (2.0 * u - 1.0) * half)
    return [{p.name: float(c[i]) for p, c in zip(parameters, cols)} for i in range(n)]


def check_step_seeds(seeds: Sequence[int], step_seeds: int) -> None:
    if not 1 <= step_seeds <= len(seeds):
        raise ValueError(f"step_seeds = {step_seeds}: give 1 to {len(seeds)} (each parameter step is run at that "
                         f"many of the centre's seeds {list(seeds)})")


DESIGN_SEED = 200  # the design runs' DEM seeds: DESIGN_SEED + i, apart from the centre's and the validation's


def check_design(parameters: Sequence[Parameter], design_runs: int, step_seeds: int = 1) -> None:
    """design_runs 0 (finite-difference steps) or a Plackett-Burman run count that holds the parameters."""
    if design_runs == 0:
        return
    if step_seeds != 1:
        raise ValueError(f"design_runs = {design_runs} replaces the parameter steps, so step_seeds = {step_seeds} "
                         "has nothing to replicate: give one or the other")
    if design_runs not in GENERATOR_ROWS or design_runs - 1 < len(parameters):
        fits = [n for n in sorted(GENERATOR_ROWS) if n - 1 >= len(parameters)]
        raise ValueError(f"design_runs = {design_runs}: give 0 (finite-difference steps) or a Plackett-Burman run "
                         f"count that holds {len(parameters)} parameters: {fits}")


def design_thetas(parameters: Sequence[Parameter], design_runs: int) -> list[dict[str, float]]:
    """The runs of a Plackett-Burman design (Plackett & Burman 1946) of `design_runs` runs, each
    parameter at the ends of its measured range (Tables 2-5: the region the calibration searches,
    the range read as data), nominal +- step where it has none. Every run estimates every
    sensitivity, so each carries the noise of the whole design, not of one step's pair of runs."""
    if design_runs == 0:
        return []
    coded = plackett_burman_matrix(design_runs)[:, :len(parameters)]
    lo = np.array([p.measured_range[0] if p.measured_range else p.nominal - abs(p.step) for p in parameters])
    hi = np.array([p.measured_range[1] if p.measured_range else p.nominal + abs(p.step) for p in parameters])
    values = np.where(coded > 0, hi, lo)
    return [{p.name: float(v) for p, v in zip(parameters, row)} for row in values]


def surrogate_points(parameters: Sequence[Parameter], candidates: Sequence[Candidate],
                     seeds: Sequence[int] = (0, 1), validation: int = 0, step_seeds: int = 1,
                     design_runs: int = 0) -> list[dict]:
    """Centre at every seed, each parameter stepped at the first `step_seeds` seeds, each
    candidate strength at every seed: an effect can change the DEM noise itself (a cohesive
    column stands or falls), so its curve carries its own replicate sd (EffectCurve.noise_sd).
    Then `validation` runs at parameter sets spread over the calibration's region
    (validation_thetas), each at its own seed, which measure the linear part's error
    (Surrogate.discrepancy_sd). One step a parameter is enough where a run's DEM noise is small
    beside what a step moves; where it is not (a cluster pile scatters by 2 deg, a step moves it
    by less), more step seeds average the noise out of the sensitivities, and a design
    (`design_runs` > 0: design_thetas, each run at its own seed, in place of the steps) averages
    it out of all of them at once: with N runs over the whole measured range, each sensitivity's
    variance is about sigma^2 / (N a^2) at half range a, against 2 sigma^2 / h^2 for one step h."""
    if not seeds:
        raise ValueError("give at least one seed for the centre")
    check_step_seeds(seeds, step_seeds)
    check_design(parameters, design_runs, step_seeds)
    centre = {p.name: p.nominal for p in parameters}
    pts = [point(centre, s) for s in seeds]
    if design_runs:
        pts.extend(point(t, DESIGN_SEED + i) for i, t in enumerate(design_thetas(parameters, design_runs)))
    else:
        for p in parameters:
            pts.extend(point({**centre, p.name: p.nominal + p.step}, s) for s in seeds[:step_seeds])
    for c in candidates:
        for s in c.strengths:
            pts.extend(point(centre, seed, c.name, s) for seed in seeds)
    pts.extend(point(t, VALIDATION_SEED + i) for i, t in enumerate(validation_thetas(parameters, validation)))
    return pts


def build_surrogate(keys: Sequence[str], parameters: Sequence[Parameter], candidates: Sequence[Candidate],
                    results: Sequence[Mapping[str, float]], seeds: Sequence[int] = (0, 1),
                    bounds: Mapping[str, tuple[float, float]] | None = None, validation: int = 0,
                    step_seeds: int = 1, design_runs: int = 0, piles: Mapping[str, str] | None = None) -> Surrogate:
    """The surrogate from the responses of `surrogate_points(parameters, candidates, seeds,
    validation, step_seeds, design_runs)`; `bounds` (by key) are the readable ranges its
    predictions are clipped to, `piles` (by key) the simulation each is read from (default:
    its test). A sensitivity is the mean over its step seeds of the step's run
    minus the centre at the same seed (common random numbers), over the step; with a design,
    the least-squares slope over the centre's and the design's runs (_design_fit).

    The discrepancy: at each validation run, the response minus the linear prediction; its mean
    square less the DEM noise that error carries (one run's and the centre mean's, sd^2 (1 + 1/n
    seeds)), floored at 0. A response that turns sharply inside the region (a silo flow that
    switches from intermittent to steady) gets a discrepancy a linear model cannot remove."""
    keys = list(keys)

    def vec(r):
        missing = [k for k in keys if k not in r]
        if missing:
            raise ValueError(f"a battery run lacks responses {missing[:4]}")
        return np.array([float(r[k]) for k in keys])

    n_seeds, it = len(seeds), iter(results)
    centre = np.array([vec(next(it)) for _ in range(n_seeds)])
    if not np.all(np.isfinite(centre)):
        bad = [keys[i] for i in np.flatnonzero(~np.all(np.isfinite(centre), axis=0))]
        raise ValueError(f"the baseline battery gave non-finite responses {bad}: check those rigs")
    check_step_seeds(seeds, step_seeds)
    check_design(parameters, design_runs, step_seeds)
    y0 = centre.mean(axis=0)
    noise = centre.std(axis=0, ddof=1) if n_seeds > 1 else np.zeros(len(keys))
    J_se = discrepancy = design_map = design_cov = None  # a design gives them; the steps none
    if design_runs:
        thetas = design_thetas(parameters, design_runs)
        runs = np.array([vec(next(it)) for _ in thetas])
        X = np.vstack([np.zeros((n_seeds, len(parameters))),  # the centre: theta - theta0 = 0
                       np.array([[t[p.name] - p.nominal for p in parameters] for t in thetas])])
        y0, J, J_se, resid_var, design_map, design_cov = _design_fit(keys, X, np.vstack([centre, runs]))
        discrepancy = np.sqrt(np.maximum(resid_var - noise**2, 0.0))  # the plane's lack of fit
    elif parameters:
        J = np.column_stack([np.mean([vec(next(it)) - centre[k] for k in range(step_seeds)], axis=0) / p.step
                             for p in parameters])
    else:
        J = np.zeros((len(keys), 0))
    effects = {}
    for c in candidates:
        # (strength, seed, key); each seed's run minus the centre at the same seed (common
        # random numbers), averaged over the seeds. A rig that could not read a response in
        # one seed (not finite: an incline whose fine tilt missed the onset) leaves that seed
        # out there; with fewer than two readings the node's sd is the centre's.
        runs = np.array([[vec(next(it)) for _ in seeds] for _ in c.strengths])
        read = np.isfinite(runs).sum(axis=1)
        if (read == 0).any():
            k, i = np.argwhere(read == 0)[0]
            raise ValueError(f"the battery could not read {keys[i]} with {c.name} at {c.strengths[k]:g} in any seed: "
                             "check that rig, or simulate the effect at another strength")
        with warnings.catch_warnings():  # the nodes with one reading get the centre's sd below
            warnings.simplefilter("ignore", RuntimeWarning)
            d = np.nanmean(runs - centre[None], axis=1)
            sd = np.where(read >= 2, np.nanstd(runs, axis=1, ddof=1), noise[None]) if n_seeds > 1 else None
        order = np.argsort(np.abs(np.array(c.strengths) - c.off))
        effects[c.name] = EffectCurve(c.off, np.r_[c.off, np.array(c.strengths)[order]],
                                      np.vstack([np.zeros(len(keys)), d[order]]),
                                      None if sd is None else np.vstack([noise, sd[order]]))
    lim = None if bounds is None else np.array([bounds.get(k, (-np.inf, np.inf)) for k in keys], dtype=float)
    sur = Surrogate(keys, list(parameters), y0, J, noise, effects, {c.name: c for c in candidates}, lim,
                    discrepancy_sd=discrepancy, J_se=J_se, design_map=design_map, design_cov=design_cov,
                    piles=None if piles is None else [piles.get(k, key_test(k)) for k in keys])
    thetas = validation_thetas(parameters, validation)
    if thetas:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a response no validation run read: 0
            err = np.array([vec(next(it)) - sur.predict(np.array([t[p.name] for p in parameters])) for t in thetas])
            ms = np.nanmean(err**2, axis=0)
        held_out = np.maximum(np.nan_to_num(ms) - noise**2 * (1.0 + 1.0 / n_seeds), 0.0)
        # with a design too, the larger of its lack of fit and the validation runs' error
        sur.discrepancy_sd = np.sqrt(np.maximum(held_out, sur.discrepancy_sd**2))
    return sur


def _design_fit(keys: Sequence[str], X: np.ndarray, Y: np.ndarray):
    """Per response, ordinary least squares of Y (runs, keys) on [1, X] (X: the runs' parameters
    less the centre), over the runs that read it (finite): the intercept (the centre's value),
    the slopes (J), their standard errors and the residual variance, which holds the DEM noise
    and whatever a plane cannot follow over the design's region (curvature, interactions).

    Also what the coefficients' errors need (Surrogate.fit_cov): per response the linear map
    from the runs to [intercept, slopes] (n_keys, 1 + n_params, n_runs; zero at a run that did
    not read it), and the residuals' covariance between responses. The runs are shared, so a run
    whose pile came out high errs in every response it moves: each pair's covariance is its
    residuals' mean product over the runs that read both, on their degrees of freedom, and the
    matrix is clipped to the nearest positive semidefinite one (pairs read on different runs
    need not give one)."""
    n_keys, n_par = Y.shape[1], X.shape[1]
    A = np.hstack([np.ones((len(X), 1)), X])
    y0, J, J_se, resid_var = np.zeros(n_keys), np.zeros((n_keys, n_par)), np.zeros((n_keys, n_par)), np.zeros(n_keys)
    maps, R = np.zeros((n_keys, n_par + 1, len(X))), np.full(Y.shape, np.nan)
    for i in range(n_keys):
        ok = np.isfinite(Y[:, i])
        dof = int(ok.sum()) - (n_par + 1)
        if dof < 1 or np.linalg.matrix_rank(A[ok]) < n_par + 1:
            raise ValueError(f"the design's runs read {keys[i]} in {int(ok.sum())} of {len(Y)}: too few to fit "
                             f"{n_par} sensitivities and a centre with an error left over; check that rig, or "
                             "use more design runs")
        maps[i][:, ok] = np.linalg.pinv(A[ok])
        coef = maps[i] @ np.where(ok, Y[:, i], 0.0)
        R[ok, i] = Y[ok, i] - A[ok] @ coef
        resid_var[i] = float(np.nansum(R[:, i] ** 2)) / dof
        cov = maps[i] @ maps[i].T * resid_var[i]  # pinv(A) pinv(A)' = (A'A)^-1
        y0[i], J[i], J_se[i] = coef[0], coef[1:], np.sqrt(np.diag(cov)[1:])
    both = np.isfinite(R).astype(float)
    dof_pair = np.maximum(both.T @ both - (n_par + 1), 1.0)
    cross = np.nan_to_num(R).T @ np.nan_to_num(R) / dof_pair
    cross[np.diag_indices(n_keys)] = resid_var
    w, v = np.linalg.eigh(cross)
    resid_cov = (v * np.maximum(w, 0.0)) @ v.T
    return y0, J, J_se, resid_var, maps, resid_cov


# --------------------------------------------------------------------------------------------
# measured data
# --------------------------------------------------------------------------------------------
MEASURED_COLUMNS = ("test", "component", "response", "value", "sd")


def read_measured(path_or_frame, component: str | None = None) -> pd.DataFrame:
    """A measured table (test, component, response, value, sd) checked and keyed 'test.response'."""
    df = path_or_frame if isinstance(path_or_frame, pd.DataFrame) else pd.read_csv(path_or_frame)
    missing = [c for c in MEASURED_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"the measured table lacks columns {missing}; it needs {', '.join(MEASURED_COLUMNS)}")
    df = df.copy()
    if component is not None:
        df = df[df["component"] == component]
        if df.empty:
            raise ValueError(f"the measured table has no rows for component {component!r}")
    for col in ("value", "sd"):
        df[col] = pd.to_numeric(df[col], errors="coerce")
    bad = df[~np.isfinite(df["value"]) | ~(df["sd"] > 0)]
    if len(bad):
        raise ValueError(f"rows {list(bad.index[:5])} need a finite value and an sd > 0 (the replicate sd of the "
                         "measurement)")
    df["key"] = df["test"].astype(str) + "." + df["response"].astype(str)
    if df["key"].duplicated().any():
        raise ValueError(f"responses measured twice: {sorted(df.loc[df['key'].duplicated(), 'key'])}")
    return df.reset_index(drop=True)


def noisy_measurement(true_values: Mapping[str, float], real_sd: Mapping[str, float],
                      rng: np.random.Generator) -> dict[str, float]:
    """What a lab would read: each true value plus Gaussian noise of its replicate sd."""
    return {k: float(v + rng.normal(0.0, real_sd[k])) for k, v in true_values.items()}


def range_rows(parameters: Sequence[Parameter], component: str) -> pd.DataFrame:
    """The measured ranges as data: value = midpoint, sd = half width / 2."""
    rows = [{"test": RANGE_TEST, "component": component, "response": p.name,
             "value": 0.5 * sum(p.measured_range), "sd": 0.25 * (p.measured_range[1] - p.measured_range[0])}
            for p in parameters if p.measured_range is not None]
    return pd.DataFrame(rows, columns=list(MEASURED_COLUMNS))


# --------------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------------
@dataclass
class Fit:
    theta: np.ndarray
    cov: np.ndarray
    chi2: float            # data part at the optimum
    dof: float             # n rows - effective number of parameters
    effect: str | None = None
    strength: float | None = None
    noise_cov: np.ndarray | None = None  # the measured rows' covariance at this fit's point (Problem.covariance)

    @property
    def var(self) -> np.ndarray:
        """Every measured row's variance at this fit's point (Problem.variance)."""
        return np.diag(self.noise_cov)


# how many times Problem.fit re-weighs where the variance depends on the point (a design's fit
# error): the weights move by the squared distance the fit moved, so a few passes settle them
FIT_PASSES = 4


class Problem:
    """Measured data against the surrogate; rows are picked by family (test name)."""

    def __init__(self, surrogate: Surrogate, measured: pd.DataFrame, calibration_tests: Iterable[str]):
        sur = surrogate.with_ranges()
        index = {k: i for i, k in enumerate(sur.keys)}
        unknown = sorted(set(measured["key"]) - set(index))
        if unknown:
            raise ValueError(f"measured responses the battery does not have: {unknown[:6]}; "
                             f"the battery has {', '.join(sur.keys[:8])}...")
        self.sur = sur
        self.measured = measured
        self.rows = np.array([index[k] for k in measured["key"]])
        self.y = measured["value"].to_numpy(float)
        self.measured_var = measured["sd"].to_numpy(float) ** 2
        self.var = self.variance()
        self.family = measured["test"].astype(str).to_numpy()
        cal = set(calibration_tests)  # test names, or single responses as "test.response"
        keys = measured["key"].to_numpy()
        absent = sorted(c for c in cal if c not in set(self.family) and c not in set(keys))
        if absent:
            raise ValueError(f"calibration tests {absent} have no measured rows")
        self.is_cal = np.isin(self.family, sorted(cal)) | np.isin(keys, sorted(cal))
        if self.is_cal.all():
            raise ValueError("every measured test is a calibration test: hold at least one test family out")
        self.held_families = sorted(set(self.family[~self.is_cal]))
        self.prior_sd = np.array([p.prior_sd for p in sur.parameters])

    def variance(self, effect: str | None = None, strength: float | None = None,
                 theta: np.ndarray | None = None) -> np.ndarray:
        """Per measured row, the measurement's variance plus the model's own (Surrogate.model_var):
        its DEM replicate variance with the effect at that strength (the centre's without one),
        the linear part's discrepancy, and the error of its fitted coefficients at `theta`
        (Surrogate.fit_cov; default the centre; zero from steps)."""
        return self.measured_var + (self.sur.model_var(effect, strength) + self.sur.fit_var(theta))[self.rows]

    @cached_property
    def same_pile_corr(self) -> np.ndarray:
        """(n_rows, n_rows) the correlation of the model's own noise between the rows read from
        one pile (Surrogate.piles), zero elsewhere and on the diagonal: the readings of one pile
        share its noise, in the lab as in DEM, so a pile that came out high errs in all of them.
        It is the design runs' residual correlation (a cone angle and a flank fit of one pile move
        together or against each other); without a design (steps, three centre seeds) there is
        no estimate, and the rows stay independent."""
        n = len(self.rows)
        if self.sur.design_cov is None:
            return np.zeros((n, n))
        cov = self.sur.design_cov[np.ix_(self.rows, self.rows)]
        sd = np.sqrt(np.diag(cov))
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.nan_to_num(cov / np.outer(sd, sd))
        pile = np.asarray(self.sur.piles, dtype=object)[self.rows]  # a range row is a pile of its own
        one_pile = pile[:, None] == pile[None, :]
        np.fill_diagonal(one_pile, False)
        return np.where(one_pile, rho, 0.0)

    def same_pile_cov(self, effect: str | None = None, strength: float | None = None) -> np.ndarray:
        """same_pile_corr scaled by the model's own sd (Surrogate.model_var) with the effect."""
        mv = np.sqrt(self.sur.model_var(effect, strength)[self.rows])
        return self.same_pile_corr * np.outer(mv, mv)

    def prediction_cov(self, theta: np.ndarray | None = None) -> np.ndarray:
        """(n_rows, n_rows) the surrogate's fit error at `theta` between the measured rows."""
        return self.sur.fit_cov(theta)[np.ix_(self.rows, self.rows)]

    def covariance(self, effect: str | None = None, strength: float | None = None,
                   theta: np.ndarray | None = None) -> np.ndarray:
        """(n_rows, n_rows) the rows' variances (`variance`) and what rows share where a design
        fitted the surrogate: its fit error at `theta` (every response is fitted to the same runs)
        and one pile's noise (same_pile_cov). Diagonal from steps."""
        if self.sur.design_cov is None:
            return np.diag(self.variance(effect, strength, theta))
        own = self.measured_var + self.sur.model_var(effect, strength)[self.rows]
        # the fit error's diagonal is each row's share of it; one pile's noise has none
        return np.diag(own) + self.prediction_cov(theta) + self.same_pile_cov(effect, strength)

    # the model at the measured rows
    def _design(self, effect, strength):
        J = self.sur.J[self.rows]
        offset = self.sur.y0[self.rows].copy()
        if effect is not None:
            offset = offset + self.sur.effects[effect](strength)[self.rows]
        return J, offset

    def whitener(self, cov: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """W with W' W = the inverse of the rows' covariance in `mask` (diagonal from steps)."""
        block = cov[np.ix_(mask, mask)]
        if self.sur.design_cov is None:
            return np.diag(1.0 / np.sqrt(np.diag(block)))
        return np.linalg.inv(np.linalg.cholesky(block))

    def fit(self, mask: np.ndarray, effect: str | None = None, strength: float | None = None) -> Fit:
        """theta by generalised least squares on the rows in `mask` (weighted, where the rows are
        independent), with the weak prior. Where the surrogate's fit error grows away from its
        centre (a design), the rows' covariance is the previous pass's point's, from the centre on
        (FIT_PASSES passes at most)."""
        J, offset = self._design(effect, strength)
        theta = self.sur.theta0
        for _ in range(FIT_PASSES if self.sur.design_map is not None else 1):
            W = self.whitener(self.covariance(effect, strength, theta), mask)
            Jw, bw = W @ J[mask], W @ (self.y[mask] - offset[mask])
            A = np.vstack([Jw, np.diag(1.0 / self.prior_sd)])
            b = np.r_[bw, np.zeros(len(self.prior_sd))]
            cov = np.linalg.pinv(A.T @ A)
            dtheta = cov @ A.T @ b
            moved = np.max(np.abs(self.sur.theta0 + dtheta - theta) / self.prior_sd, initial=0.0)
            theta = self.sur.theta0 + dtheta
            if moved < 1e-6:
                break
        r = bw - Jw @ dtheta
        hat = np.trace(Jw @ cov @ Jw.T)
        # the rows' covariance where the fit ended: the gate and the predictions are read there
        noise = self.covariance(effect, strength, theta)
        return Fit(theta, cov, float(r @ r), float(mask.sum() - hat), effect, strength, noise)

    def fit_effect(self, mask: np.ndarray, effect: str) -> tuple[Fit, np.ndarray, np.ndarray]:
        """Profile the effect's strength on its grid: the best fit and the profile (grid,
        deviance of each grid point's fit)."""
        grid = self.sur.candidates[effect].grid()
        fits = [self.fit(mask, effect, float(s)) for s in grid]
        dev = np.array([self.deviance(f, mask) for f in fits])
        return fits[int(np.argmin(dev))], grid, dev

    def deviance(self, fit: Fit, mask: np.ndarray) -> float:
        """-2 log posterior of the rows in `mask` at a fit, up to one constant for every fit:
        chi-square, the weak prior, and the log of each row's variance (of the rows' covariance's
        determinant where they share noise). The variance depends on
        the effect and its strength (a standing-or-falling column is noisier than a heap), so
        without that term a strength where the model is noisy would win by its noise alone."""
        d = (fit.theta - self.sur.theta0) / self.prior_sd
        if self.sur.design_cov is None:
            return float(fit.chi2 + d @ d + np.sum(np.log(fit.var[mask])))
        return float(fit.chi2 + d @ d + np.linalg.slogdet(fit.noise_cov[np.ix_(mask, mask)])[1])

    def chi2(self, fit: Fit, mask: np.ndarray, extra_var: np.ndarray | float = 0.0) -> float:
        """Chi-square of the rows in `mask` at a fit's point, with `extra_var` added to each
        row's variance (0: the fit's own chi2)."""
        J, offset = self._design(fit.effect, fit.strength)
        r = self.y[mask] - offset[mask] - J[mask] @ (fit.theta - self.sur.theta0)
        if self.sur.design_cov is None:
            return float(np.sum(r**2 / (fit.var[mask] + extra_var)))
        cov = fit.noise_cov[np.ix_(mask, mask)] + np.diag(np.broadcast_to(extra_var, r.shape))
        return float(r @ np.linalg.solve(cov, r))

    def predict(self, fit: Fit, mask: np.ndarray, baseline_noise: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance (parameter + measurement + DEM noise) at the rows in `mask`; the DEM
        noise is the fit's effect's at its strength, or the baseline's with `baseline_noise`."""
        J, offset = self._design(fit.effect, fit.strength)
        mean = offset[mask] + J[mask] @ (fit.theta - self.sur.theta0)
        noise = self.variance(theta=fit.theta) if baseline_noise else fit.var
        var = np.einsum("ij,jk,ik->i", J[mask], fit.cov, J[mask]) + noise[mask]
        return mean, var

    def family_mask(self, family: str) -> np.ndarray:
        """The held-out rows of one test family (a family may lend some responses to the calibration)."""
        return (self.family == family) & ~self.is_cal


# --------------------------------------------------------------------------------------------
# the diagnosis
# --------------------------------------------------------------------------------------------
@dataclass
class Diagnosis:
    verdict: str                    # "no detectable gap" | "explained by <effect>" | "unexplained"
    gap_detected: bool
    gate: dict
    residual_map: pd.DataFrame      # per measured response: role, measured, predicted, z
    ranking: pd.DataFrame           # per candidate: score, strength, interval, explained share
    best: str | None
    ties: list[dict]
    shrink: dict
    parameters: pd.DataFrame        # calibrated values vs measured ranges, baseline and with the effect

    def to_json(self) -> dict:
        def clean(v):
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list):
                return [clean(x) for x in v]
            if isinstance(v, (np.floating, np.integer, np.bool_)):
                return clean(v.item())
            return v

        return clean({"verdict": self.verdict, "gap_detected": self.gap_detected, "gate": self.gate,
                      "best": self.best, "ties": self.ties, "shrink": self.shrink,
                      "ranking": self.ranking.to_dict(orient="records"),
                      "residual_map": self.residual_map.to_dict(orient="records"),
                      "parameters": self.parameters.to_dict(orient="records")})


def held_out_covariance(prob: Problem, fit_cal: Fit) -> np.ndarray:
    """The gate's covariance of the held-out residuals r = y_h - J_h theta_hat: the calibration's
    parameter uncertainty carried through J and the rows' own covariance at the calibrated point.
    Where a design fitted the surrogate, held-out rows share noise with the calibration's rows
    (one pile's readings, the fit error of one set of runs): with the calibration's gain
    G = cov J_c' S_cc^-1 and K = J_h G, the shared part S_hc adds -K S_ch - S_hc K' (linear
    propagation at the calibrated point; the calibration's own rows are in its cov already)."""
    cal, held = prob.is_cal, ~prob.is_cal
    J = prob.sur.J[prob.rows]
    S = fit_cal.noise_cov
    V = J[held] @ fit_cal.cov @ J[held].T + S[np.ix_(held, held)]
    if prob.sur.design_cov is None:  # steps: the rows are independent
        return V
    K = J[held] @ fit_cal.cov @ np.linalg.solve(S[np.ix_(cal, cal)], J[cal]).T
    S_hc = S[np.ix_(held, cal)]
    return V - K @ S_hc.T - S_hc @ K.T


def gate_p_values(chi_held, n_held: int, chi_cal, dof_cal: float):
    """(held-out p, calibration p) of the gate's two chi-square tests (scalars or arrays); without
    misfit degrees of freedom there is no calibration test (p 1)."""
    p_held = stats.chi2.sf(chi_held, n_held)
    p_cal = stats.chi2.sf(chi_cal, max(dof_cal, 1e-9)) if dof_cal > 0.5 else np.ones_like(p_held)
    return p_held, p_cal


def _gate(prob: Problem, fit_cal: Fit, alpha: float) -> dict:
    held = ~prob.is_cal
    J, offset = prob._design(fit_cal.effect, fit_cal.strength)
    r = prob.y[held] - offset[held] - J[held] @ (fit_cal.theta - prob.sur.theta0)
    chi_held = float(r @ np.linalg.solve(held_out_covariance(prob, fit_cal), r))
    p_held, p_cal = (float(p) for p in gate_p_values(chi_held, int(held.sum()), fit_cal.chi2, fit_cal.dof))
    return {"alpha": alpha, "held_out_chi2": chi_held, "held_out_dof": int(held.sum()), "held_out_p": p_held,
            "calibration_chi2": fit_cal.chi2, "calibration_dof": float(fit_cal.dof), "calibration_p": p_cal,
            "gap_detected": bool(min(p_held, p_cal) < alpha / 2)}


def _signature_share(prob: Problem, effect: str, residual: np.ndarray) -> float:
    """Share of the (whitened) held-out residual along the effect's signature with the
    baseline's own directions (the columns of J over all measured rows) projected out."""
    c = prob.sur.candidates[effect]
    far = max(c.strengths, key=lambda s: abs(s - c.off))
    w = 1.0 / np.sqrt(prob.var)
    s = prob.sur.effects[effect](far)[prob.rows] * w
    Jw = prob.sur.J[prob.rows] * w[:, None]
    if Jw.shape[1]:
        q, _ = np.linalg.qr(Jw)
        s = s - q @ (q.T @ s)
    held = ~prob.is_cal
    s_h, r_h = s[held], residual[held]
    if not np.any(s_h) or not np.any(r_h):
        return 0.0
    return float((s_h @ r_h) ** 2 / ((s_h @ s_h) * (r_h @ r_h)))


def _separating_test(prob: Problem, fit_a: Fit, fit_b: Fit, real_sd: Mapping[str, float]) -> dict:
    """The battery response (measured or not) whose predictions under two refits differ most,
    in units of its real measurement sd."""
    sur = prob.sur
    ya = sur.predict(fit_a.theta, fit_a.effect, fit_a.strength)
    yb = sur.predict(fit_b.theta, fit_b.effect, fit_b.strength)
    best = {"response": None, "separation_sd": 0.0}
    for i, k in enumerate(sur.keys):
        sd = real_sd.get(k)
        if not sd:
            continue
        sep = abs(ya[i] - yb[i]) / math.sqrt(sd**2 + sur.model_var()[i])
        if sep > best["separation_sd"]:
            best = {"response": k, "separation_sd": float(sep), "measured": bool(k in set(prob.measured["key"]))}
    return best


def diagnose(surrogate: Surrogate, measured: pd.DataFrame, calibration_tests: Iterable[str],
             candidates: Iterable[str] | None = None, alpha: float = 0.01,
             real_sd: Mapping[str, float] | None = None) -> Diagnosis:
    """The whole diagnosis of one measured table (see the module docstring).

    `candidates`: the effects considered (default: every effect the surrogate has);
    `real_sd`: replicate sd of every battery response (for naming the test that would separate
    tied candidates; default: the measured sds only)."""
    prob = Problem(surrogate, measured, calibration_tests)
    names = list(surrogate.effects) if candidates is None else list(candidates)
    unknown = sorted(set(names) - set(surrogate.effects))
    if unknown:
        raise ValueError(f"effects {unknown} have no signature in the surrogate; it has {sorted(surrogate.effects)}")
    real_sd = dict(real_sd or {}) | dict(zip(measured["key"], measured["sd"]))
    n = len(prob.y)
    everything = np.ones(n, bool)

    # 1-2: calibrate on the calibration tests, map the residuals, gate
    fit_cal = prob.fit(prob.is_cal)
    mean, var = prob.predict(fit_cal, everything)
    z_base = (prob.y - mean) / np.sqrt(var)
    gate = _gate(prob, fit_cal, alpha)
    rmap = pd.DataFrame({"key": measured["key"], "test": prob.family, "component": measured["component"],
                         "role": np.where(prob.is_cal, "calibration", "held-out"), "measured": prob.y,
                         "sd": np.sqrt(prob.var), "predicted": mean, "predicted_sd": np.sqrt(var), "z": z_base})

    # 3: candidates, each refit (theta + its strength) on every measured row
    held = ~prob.is_cal
    resid_w = (prob.y - mean) / np.sqrt(prob.var)
    dev0 = prob.deviance(prob.fit(everything), everything)
    penalty = math.log(n)
    rows, fits, z_after = [], {}, {}
    for name in names:
        fit_k, grid, dev = prob.fit_effect(everything, name)
        fits[name] = fit_k
        refit_dof = fit_k.dof - 1.0  # the strength is one more fitted number (a switch is one choice)
        # the gate, not the fit or the score, also counts the surrogate's interpolation error
        # at the refit strength: a larger variance in the score would favour the effects whose
        # curves are known worst
        sd_int = prob.sur.interpolation_sd(name, fit_k.strength)[prob.rows]
        gate_chi2 = prob.chi2(fit_k, everything, sd_int**2)
        inside = grid[dev <= dev.min() + PROFILE_CHI2]
        # strength fixed at the refit, theta calibrated on the calibration tests only: the
        # held-out rows are then predicted, not fitted, by the baseline parameters
        # (z with the baseline's DEM noise: the shrink is the mean's, not a wider spread's)
        fit_fixed = prob.fit(prob.is_cal, name, fit_k.strength)
        m_k, v_k = prob.predict(fit_fixed, everything, baseline_noise=True)
        z_k = (prob.y - m_k) / np.sqrt(v_k)
        z_after[name] = z_k
        rows.append({"effect": name, "score": dev0 - (float(dev.min()) + penalty), "strength": float(fit_k.strength),
                     "strength_low": float(inside.min()), "strength_high": float(inside.max()),
                     # at the far end of the grid the answer is an extrapolation: simulate stronger
                     "at_grid_edge": bool(len(grid) > 2 and fit_k.strength == grid[-1]),
                     "explained_share": _signature_share(prob, name, resid_w),
                     "held_out_rms_z": float(np.sqrt(np.mean(z_k[held] ** 2))),
                     "refit_chi2": fit_k.chi2, "gate_chi2": gate_chi2, "refit_dof": refit_dof,
                     "refit_p": float(stats.chi2.sf(gate_chi2, max(refit_dof, 1.0))),
                     "interpolation_rms_sd": float(np.sqrt(np.mean(sd_int**2)))})
    ranking = pd.DataFrame(rows).sort_values("score", ascending=False).reset_index(drop=True) if rows else \
        pd.DataFrame(columns=["effect", "score"])
    rms_before = float(np.sqrt(np.mean(z_base[held] ** 2)))
    # "the gap": the held-out responses the baseline misses by 2 sd or more
    in_gap = held & (np.abs(z_base) >= 2.0)

    best, ties, verdict = None, [], "no detectable gap"
    shrink = {"held_out_rms_z_before": rms_before, "held_out_rms_z_after": None, "shrink": None}
    if gate["gap_detected"]:
        verdict = "unexplained"
        if len(ranking) and ranking.loc[0, "score"] > 0:
            top = ranking.loc[0]
            if top["refit_p"] >= alpha / 2:
                best = str(top["effect"])
                verdict = f"explained by {best}"
                after = float(top["held_out_rms_z"])
                gap_before = float(np.sqrt(np.mean(z_base[in_gap] ** 2))) if in_gap.any() else None
                gap_after = float(np.sqrt(np.mean(z_after[best][in_gap] ** 2))) if in_gap.any() else None
                shrink = {"held_out_rms_z_before": rms_before, "held_out_rms_z_after": after,
                          "shrink_all_held_out": 1.0 - after / rms_before if rms_before > 0 else None,
                          "gap_responses": list(prob.measured["key"][in_gap]),
                          "gap_rms_z_before": gap_before, "gap_rms_z_after": gap_after,
                          "shrink": 1.0 - gap_after / gap_before if gap_before else None}
                for r in ranking.iloc[1:].itertuples():
                    if r.score > 0 and top["score"] - r.score < TIE_MARGIN:
                        ties.append({"effect": r.effect, "score_gap": float(top["score"] - r.score),
                                     "separated_by": _separating_test(prob, fits[best], fits[r.effect], real_sd)})
            else:
                shrink["best_candidate"] = str(top["effect"])
                shrink["best_candidate_refit_p"] = float(top["refit_p"])

    # calibrated values against the measured ranges: baseline, and with the chosen effect fixed
    params = []
    fit_eff = prob.fit(prob.is_cal, best, fits[best].strength) if best else None
    for j, p in enumerate(surrogate.parameters):
        lo, hi = p.measured_range if p.measured_range else (np.nan, np.nan)
        row = {"parameter": p.name, "measured_low": lo, "measured_high": hi, "baseline": float(fit_cal.theta[j]),
               "baseline_sd": float(math.sqrt(fit_cal.cov[j, j])),
               "baseline_inside": bool(lo <= fit_cal.theta[j] <= hi) if p.measured_range else None}
        if fit_eff is not None:
            row.update({"with_effect": float(fit_eff.theta[j]),
                        "with_effect_inside": bool(lo <= fit_eff.theta[j] <= hi) if p.measured_range else None})
        params.append(row)
    return Diagnosis(verdict, gate["gap_detected"], gate, rmap, ranking, best, ties, shrink, pd.DataFrame(params))


# --------------------------------------------------------------------------------------------
# the blind benchmark's bookkeeping
# --------------------------------------------------------------------------------------------
def confusion(cases: pd.DataFrame) -> pd.DataFrame:
    """Rows: the truth (effect, 'none' or 'out-of-library'); columns: the verdict's effect,
    'none' (no detectable gap) or 'unexplained'."""
    return pd.crosstab(cases["truth"], cases["called"], dropna=False)


def called_label(d: Diagnosis) -> str:
    return d.best if d.best else ("none" if not d.gap_detected else "unexplained")
