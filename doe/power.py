"""The power of the gap gate: how likely the battery is to see a candidate effect at a strength.

The diagnosis (doe.diagnosis) says "no detectable gap" when its gate does not fire. That is an
answer only with its power beside it: an effect the battery cannot see at the strengths a material
plausibly has is not ruled out by a quiet gate. This module asks, for each candidate effect and
strength, the question the blind benchmark asks of DEM twins, but of the surrogate's own model:

    y = y0 + d_k(phi) + e,   e ~ N(0, measurement var + the model's var with the effect at phi)

(the readings of one pile correlated as the gate has them, where a design estimated it)

at the rows of a measured table (their sd; the values are not used), calibrated and gated exactly
as `diagnose` does: weighted (generalised, where a design gives rows shared noise) least
squares of the baseline parameters on the calibration rows, with the weak prior; chi-square of
the held-out residuals with their full covariance, and of the calibration misfit; the gate
fires when either p-value is below alpha / 2. Both statistics are linear-Gaussian in e, so the
power is computed by drawing e (common random numbers along the strength grid, so the curve is
smooth) and applying the gate's linear maps: it includes the joint
dependence of the two tests and the effect's own DEM noise, which a single noncentral chi-square
would not. Where the effect leaves the noise alone and every row is a fresh draw, the held-out
statistic is noncentral chi-square with noncentrality `lambda_held` (tests/test_doe_power.py
checks the draws against it).

The measured ranges are fixed data, not redrawn: how far the material's true parameters lie from
their midpoints moves the power (a material at the edge of a range is flagged more easily), so
the power is for a stated material, by default the surrogate's centre.

Where a design fitted the surrogate, the truth differs from it by the design's fit error
(Surrogate.fit_cov, at the material's point): the draws carry it, as the gate counts it, so the
power is over the designs that could have been run, not for the one that was.

What it leaves out: the response bounds (a reading clipped at a rig's limit) and the surrogate's
interpolation error along the effect's curve, which the gate does not use either.
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from doe.diagnosis import RANGE_TEST, Problem, Surrogate, gate_p_values, held_out_covariance


class _GateMaps:
    """The gate of `diagnose` as linear maps of the measured deviation from the centre: the
    calibration fit's covariance and degrees of freedom (Problem.fit, which do not depend on the
    values), the held-out covariance and the p-values of doe.diagnosis' gate."""

    def __init__(self, prob: Problem):
        self.prob = prob
        cal, held = prob.is_cal, ~prob.is_cal
        fit = prob.fit(cal)
        J = prob.sur.J[prob.rows]
        self.W_cal = prob.whitener(fit.noise_cov, cal)  # the fit's own weights (a design's: at its point)
        self.G = fit.cov @ (self.W_cal.T @ self.W_cal @ J[cal]).T   # dtheta = G y_cal
        self.J_cal, self.J_held = J[cal], J[held]
        self.dof_cal = fit.dof
        self.V = held_out_covariance(prob, fit)
        self.V_inv = np.linalg.inv(self.V)
        self.V_diag = np.diag(self.V)
        self.n_held = int(held.sum())

    def residuals(self, dev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(whitened calibration residuals, held-out residuals) of deviations dev (..., n_rows)."""
        cal, held = self.prob.is_cal, ~self.prob.is_cal
        dtheta = dev[..., cal] @ self.G.T
        r_cal = (dev[..., cal] - dtheta @ self.J_cal.T) @ self.W_cal.T
        r_held = dev[..., held] - dtheta @ self.J_held.T
        return r_cal, r_held

    def fires(self, dev: np.ndarray, alpha: float) -> np.ndarray:
        r_cal, r_held = self.residuals(dev)
        chi_held = np.einsum("...i,ij,...j->...", r_held, self.V_inv, r_held)
        p_held, p_cal = gate_p_values(chi_held, self.n_held, np.sum(r_cal**2, axis=-1), self.dof_cal)
        return np.minimum(p_held, p_cal) < alpha / 2


def _signature(sur: Surrogate, effects: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(mean shift, model variance) over the surrogate's keys with `effects` on: their signatures
    add; the noise is the noisiest effect's at each response (the centre's with none)."""
    shift = np.zeros(len(sur.keys))
    var = sur.model_var()
    for name, phi in effects.items():
        shift = shift + sur.effects[name](float(phi))
        var = np.maximum(var, sur.model_var(name, float(phi)))
    return shift, var


class GatePower:
    """Power of the gap gate on one measured table's rows.

    The battery rows' values are not used, only their sds: each replicate experiment draws them
    anew. The measured ranges (Tables 2-5) are the same data in every replicate, so their rows keep
    their values, and the material's true parameters `theta` (default: the surrogate's centre)
    decide how far the calibration is pulled from them.

    `replicates`: each battery row the mean of that many lab replicates (its sd / sqrt(replicates);
    the measured ranges keep theirs): whether more lab work would reveal the effect, or the DEM
    noise and the calibration's own freedom hide it anyway."""

    def __init__(self, surrogate: Surrogate, measured: pd.DataFrame, calibration_tests: Iterable[str],
                 alpha: float = 0.01, n_draws: int = 4000, seed: int = 0, replicates: int = 1):
        if replicates < 1:
            raise ValueError(f"replicates = {replicates}: give 1 or more lab replicates per test")
        if replicates > 1:
            measured = measured.copy()
            lab = measured["test"] != RANGE_TEST
            measured.loc[lab, "sd"] = measured.loc[lab, "sd"] / np.sqrt(replicates)
        self.prob = prob = Problem(surrogate, measured, list(calibration_tests))
        if np.any(prob.var <= 0):
            zero = list(prob.measured["key"][prob.var <= 0])[:5]
            raise ValueError(f"rows without any variance (no measurement sd, no DEM noise): {zero}; "
                             "their gate is undefined, give them an sd")
        self.maps = _GateMaps(prob)
        self.alpha = alpha
        self.is_range = prob.family == RANGE_TEST
        self.range_dev = np.where(self.is_range, prob.y - prob.sur.y0[prob.rows], 0.0)
        self.z = np.random.default_rng(seed).standard_normal((n_draws, len(prob.rows)))
        self.same_pile = prob.same_pile_corr

    def _theta(self, theta: Mapping[str, float] | None) -> np.ndarray:
        sur = self.prob.sur
        names = [p.name for p in sur.parameters]
        unknown = sorted(set(theta or {}) - set(names))
        if unknown:
            raise ValueError(f"parameters {unknown} are not the surrogate's; it has {names}")
        return np.array([float((theta or {}).get(n, t0)) for n, t0 in zip(names, sur.theta0)])

    def _signature(self, effects: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """(the effects' mean shift, the model's variance) at the measured rows; 0 at the ranges."""
        shift, model_var = _signature(self.prob.sur, effects)
        return np.where(self.is_range, 0.0, shift[self.prob.rows]), model_var[self.prob.rows]

    def deviations(self, effects: Mapping[str, float], theta: Mapping[str, float] | None = None) -> np.ndarray:
        """(n_draws, n_rows): replicate experiments' measured values less the surrogate's centre."""
        prob, lab = self.prob, ~self.is_range
        signature, model_var = self._signature(effects)
        theta_v = self._theta(theta)
        dtheta = theta_v - prob.sur.theta0
        mean = signature + np.where(lab, prob.sur.J[prob.rows] @ dtheta, self.range_dev)
        # the lab rows' noise as the gate has it (Problem.covariance): measurement and model, the
        # readings of one pile correlated (Problem.same_pile_corr), and a design's fit error at
        # the material's point, for the truth is not the surrogate a design estimated (both
        # zero without a design)
        sd = np.sqrt(prob.measured_var + model_var)[lab]
        model_sd = np.sqrt(model_var)[lab]
        fit_error = prob.prediction_cov(theta_v)[np.ix_(lab, lab)]
        cov = np.diag(sd**2) + fit_error + self.same_pile[np.ix_(lab, lab)] * np.outer(model_sd, model_sd)
        dev = np.tile(mean, (len(self.z), 1))
        dev[:, lab] += self.z[:, lab] @ np.linalg.cholesky(cov).T
        return dev

    def __call__(self, effects: Mapping[str, float], theta: Mapping[str, float] | None = None) -> dict:
        """Power at `effects` ({name: strength}; empty: the gate's false-positive rate) for a
        material at `theta`, with the noncentralities of the effect's own mean residuals (held-out
        with the gate's covariance, calibration whitened) and the held-out response that carries
        most of them."""
        prob = self.prob
        power = float(np.mean(self.maps.fires(self.deviations(effects, theta), self.alpha)))
        signature, _ = self._signature(effects)
        r_cal, r_held = self.maps.residuals(signature)
        z_held = r_held / np.sqrt(self.maps.V_diag)
        top = int(np.argmax(np.abs(z_held))) if len(z_held) else None
        keys = prob.measured["key"].to_numpy()[~prob.is_cal]
        family, lam_family = self._strongest_family(r_held)
        return {"power": power, "lambda_held": float(r_held @ self.maps.V_inv @ r_held),
                "lambda_calibration": float(r_cal @ r_cal), "held_out_dof": self.maps.n_held,
                "strongest_response": None if top is None else str(keys[top]),
                "strongest_z": None if top is None else float(z_held[top]),
                "strongest_family": family, "strongest_family_lambda": lam_family}

    def _strongest_family(self, r_held: np.ndarray) -> tuple[str | None, float | None]:
        """The held-out test family whose rows alone (their block of the gate's covariance) carry
        the largest noncentrality: the test to replicate when the signature is spread thin."""
        fam = self.prob.family[~self.prob.is_cal]
        V = self.maps.V
        best = (None, None)
        for f in sorted(set(fam)):
            i = np.flatnonzero(fam == f)
            lam = float(r_held[i] @ np.linalg.solve(V[np.ix_(i, i)], r_held[i]))
            if best[1] is None or lam > best[1]:
                best = (str(f), lam)
        return best


def strength_for_power(grid: np.ndarray, power: np.ndarray, target: float) -> float | None:
    """The first strength outward from the off value (grid[0]) where the power reaches `target`,
    linear between grid points; None when the grid never reaches it."""
    above = np.flatnonzero(power >= target)
    if not above.size:
        return None
    k = int(above[0])
    if k == 0:
        return float(grid[0])
    p0, p1 = power[k - 1], power[k]
    return float(grid[k - 1] + (target - p0) / (p1 - p0) * (grid[k] - grid[k - 1]))


def detectability(surrogate: Surrogate, measured: pd.DataFrame, calibration_tests: Iterable[str],
                  effects: Sequence[str] | None = None, strengths: Mapping[str, float] | None = None,
                  theta: Mapping[str, float] | None = None, alpha: float = 0.01,
                  targets: Sequence[float] = (0.5, 0.8), replicates: int = 10, n_draws: int = 4000,
                  seed: int = 0) -> pd.DataFrame:
    """What a measured table's rows can see, for a material at `theta` (default: the surrogate's
    centre). A first row "none": the gate's false-positive rate. Then one row per candidate: the
    gate's power at `strengths[effect]` (default: its farthest simulated strength), the same with
    every test the mean of `replicates` lab replicates, the strength at which the power reaches
    each target along its grid (None: not within the grid, 1.25 x the farthest simulated
    strength; for a switch, its simulated values only), and the held-out response that carries
    most of the signature once the calibration has absorbed what it can."""
    names = list(surrogate.effects) if effects is None else list(effects)
    unknown = sorted(set(names) - set(surrogate.effects))
    if unknown:
        raise ValueError(f"effects {unknown} have no signature in the surrogate; it has {sorted(surrogate.effects)}")
    gate = GatePower(surrogate, measured, calibration_tests, alpha, n_draws, seed)
    more = GatePower(surrogate, measured, calibration_tests, alpha, n_draws, seed, replicates)
    null = gate({}, theta)
    rows = [{"effect": "none", "strength": None, "power": null["power"],
             f"power_{replicates}_replicates": more({}, theta)["power"]}]
    for name in names:
        cand = surrogate.candidates[name]
        phi = float((strengths or {}).get(name, max(cand.strengths, key=lambda s: abs(s - cand.off))))
        at = gate({name: phi}, theta)
        grid = cand.grid()
        curve = np.array([gate({name: float(s)}, theta)["power"] for s in grid])
        row = {"effect": name, "strength": phi, "power": at["power"],
               f"power_{replicates}_replicates": more({name: phi}, theta)["power"],
               "lambda_held": at["lambda_held"], "lambda_calibration": at["lambda_calibration"],
               "strongest_response": at["strongest_response"], "strongest_z": at["strongest_z"],
               "strongest_family": at["strongest_family"], "strongest_family_lambda": at["strongest_family_lambda"]}
        for t in targets:
            row[f"strength_for_power_{t:g}"] = strength_for_power(grid, curve, t)
        rows.append(row)
    return pd.DataFrame(rows)


def binomial_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a rate k/n (for comparing predicted power with observed rates)."""
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def calibration_of_power(power: Sequence[float], fired: Sequence[bool], bins: Sequence[float] = (0, 0.2, 0.8, 1.0)
                         ) -> list[dict]:
    """Predicted power against the observed firing rate, in bins of predicted power: for each bin
    the cases, the mean prediction, the observed rate with its 95% interval, and whether the mean
    prediction lies inside it."""
    p, f = np.asarray(power, float), np.asarray(fired, bool)
    out = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (p >= lo) & ((p < hi) if hi < bins[-1] else (p <= hi))
        n = int(sel.sum())
        if not n:
            continue
        k = int(f[sel].sum())
        ci = binomial_interval(k, n)
        mean = float(p[sel].mean())
        out.append({"predicted_from": lo, "predicted_to": hi, "cases": n, "mean_predicted": mean,
                    "observed": k / n, "observed_low": ci[0], "observed_high": ci[1],
                    "consistent": bool(ci[0] <= mean <= ci[1])})
    return out


__all__ = ["GatePower", "detectability", "strength_for_power", "binomial_interval", "calibration_of_power"]
