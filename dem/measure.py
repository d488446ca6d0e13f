"""Angle of repose read from a pile the way a photograph of its flank is read.

For each of `n_sides` azimuthal sectors around the pile axis: bin the radius in bins one mean
diameter wide, take the surface height of a bin as the highest sphere top (z + r) in it, find
the pile's toe as the outer edge of the contiguous run of bins (from the axis outwards) whose
surface stands at least `toe_height_diameters` diameters above the plate (this ignores a
scattered monolayer of run-away particles), and fit a straight generatrix h = a + b r by least
squares through the bins whose centres lie in [fit_lo, fit_hi] x toe radius. The side's angle
is atan(-b). The pile's angle is the mean over sides; the spread over sides is reported too.

The cone cross-check atan(H / R_toe) is biased high (a known defect, kept so that published
readings stay comparable): H is the apex above the plate but R_toe the radius of a toe point
toe_height_diameters up, so a straight cone of angle t reads atan(tan t * H / (H - h_toe)).

The chord reading atan((H - h_toe) / R_c) is the whole-pile reading without that bias: the
slope of the line from the toe point (height h_toe, radius R_c) to the apex. R_c is the mean
toe radius less half a bin: the surface crosses h_toe somewhere inside the last bin that reaches
it, at its centre on average, while R_toe is that bin's outer edge. A uniform offset of the
surface (sphere tops standing above or below the ideal cone) moves the apex and the toe point
alike and leaves the chord unchanged. It needs no flank window, so it reads piles too low for
the flank fit's bins, but not arbitrarily low ones: the apex is one sphere top, uncertain by
about +-d/2 (sd d/sqrt(12)), which against a rise of n diameters is an error of 0.29/n in tan t,
so the chord is reported only where H - h_toe >= `min_chord_diameters` diameters (default 2.5:
a pile about 4.5 diameters high; at most 3 deg sd at 35 deg). On cones carved from a random
packing (dem.synthetic_piles; `reposelab study-reader --packings 5 --heights 4 5 6 10 20`, mean
of 5 packings) of 15/25/35 deg the chord read 14.9/24.5/36.2 deg at 5 d high (sd 0.7/1.1/2.6),
14.7/24.0/35.3 at 6 d, 14.5/24.6/33.0 at 10 d and 14.8/24.6/34.5 at 20 d, where the flank fit
read 13.3/21.5/28.1 at 6 d (its window sees the under-filled apex) and the cone 20.6/32.5/44.6.
With the gate removed, 4 d high cones (a rise of about 2 d) read 17/35/41 deg by the chord.
On a rounded mound the chord is the mean slope from toe to apex, shallower than the steepest
part of the flank.

Where the fitted line still stands above half the side's height at the toe, the window lies on
the flat top of a column or mesa (a cohesive material that keeps the cylinder's shape) and the
flank is the cliff beyond it; that side's angle is read from the silhouette instead, the
outermost particle extent at each height between the toe height and 80% of the side's height
(`_cliff_angle`; 90 deg for a vertical wall). Only a side standing at least 4 diameters above
the toe height is read so: a low mound's flat profile is its flank.

A side is read only when its window holds at least `min_fit_bins` surface bins. A bin's height
is a sphere top, uncertain by about +-1/2 diameter (uniform, sd d/sqrt(12)); through n bins one
diameter apart that alone gives the slope a standard error of 1 / sqrt(n (n^2 - 1)): 0.41, 0.20,
0.13 for n = 2, 3, 4 (22, 11, 7 degrees near a flat flank). The default of 4 keeps that
quantisation error under about 7 degrees: a layer two or three seeds thick has a toe a few bins
out, whose two- or three-bin "flanks" read anything from -60 to +20 degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SideProfile:
    azimuth_deg: float          # centre of the sector
    radius_m: np.ndarray        # bin centres
    height_m: np.ndarray        # surface height per bin (nan where empty)
    toe_radius_m: float
    fit_intercept_m: float
    fit_slope: float
    angle_deg: float


@dataclass
class PileAngle:
    angle_deg: float                    # mean over sides
    angles_by_side_deg: list[float]
    sd_deg: float
    cone_angle_deg: float               # atan(H / mean toe radius), a cross-check (biased high)
    height_m: float
    toe_radius_m: float
    bin_m: float = float("nan")          # the particle diameter the bins and toe height were set by
    chord_angle_deg: float = float("nan")  # atan((H - h_toe) / toe-point radius); nan on a pile too low
    sides: list[SideProfile] = field(repr=False, default_factory=list)


def measure_pile_angle(x: np.ndarray, radius: np.ndarray, axis_xy=(0.0, 0.0), plate_z: float = 0.0,
                       n_sides: int = 8, bin_diameters: float = 1.0, toe_height_diameters: float = 2.0,
                       fit_lo: float = 0.2, fit_hi: float = 0.8, bin_m: float | None = None,
                       min_fit_bins: int = 4, min_chord_diameters: float = 2.5) -> PileAngle:
    """`bin_m`: the particle diameter that sets the bin width and toe height (default: the
    mean sphere diameter; for clumps pass their mean volume-equivalent diameter, as
    dem.rigs.lifting_cylinder does)."""
    if n_sides < 4:
        raise ValueError(f"read the pile on at least 4 sides (got {n_sides})")
    if not (0.0 <= fit_lo < fit_hi <= 1.0):
        raise ValueError(f"fit window [{fit_lo}, {fit_hi}] must satisfy 0 <= lo < hi <= 1 (fractions of the toe radius)")
    if min_fit_bins < 2:
        raise ValueError(f"a generatrix needs at least 2 surface bins (min_fit_bins = {min_fit_bins})")
    x = np.asarray(x, dtype=np.float64)
    if x.shape[0] < 10:
        raise ValueError("a pile needs at least 10 particles to read an angle")
    d = 2.0 * float(np.mean(radius)) if bin_m is None else float(bin_m)
    dr = bin_diameters * d
    h_toe = plate_z + toe_height_diameters * d
    rx, ry = x[:, 0] - axis_xy[0], x[:, 1] - axis_xy[1]
    r = np.hypot(rx, ry)
    phi = np.mod(np.arctan2(ry, rx), 2 * np.pi)
    top = x[:, 2] + radius
    n_bins = int(np.ceil((r.max() + dr) / dr))
    sides = []
    for s in range(n_sides):
        in_side = (phi >= 2 * np.pi * s / n_sides) & (phi < 2 * np.pi * (s + 1) / n_sides)
        bins = np.minimum((r[in_side] / dr).astype(np.int64), n_bins - 1)
        height = np.full(n_bins, -np.inf)
        np.maximum.at(height, bins, top[in_side])
        height[~np.isfinite(height)] = np.nan
        centres = (np.arange(n_bins) + 0.5) * dr
        last = -1
        for b in range(n_bins):
            if np.isfinite(height[b]) and height[b] >= h_toe:
                last = b
            elif last >= 0 or b > 2:
                break
        toe = (last + 1) * dr
        sel = (centres >= fit_lo * toe) & (centres <= fit_hi * toe) & np.isfinite(height)
        if sel.sum() >= min_fit_bins:
            slope, intercept = np.polyfit(centres[sel], height[sel] - plate_z, 1)
            angle = math.degrees(math.atan(-slope))
            side_top = float(np.nanmax(height[: last + 1])) - plate_z
            toe_h = h_toe - plate_z
            if side_top - toe_h >= 4 * d and intercept + slope * toe > toe_h + 0.5 * (side_top - toe_h):
                # the line still stands above half the height at the toe: the window lies on a
                # plateau (a column or mesa) and the flank is the cliff beyond it. Only on a side
                # standing 4 diameters above the toe height, which gives the silhouette five
                # levels or more (a low mound's flat profile is its flank, not a plateau)
                angle = _cliff_angle(r[in_side], radius[in_side], top[in_side] - plate_z, toe + d, toe_h,
                                     0.8 * side_top, 0.5 * d, min_fit_bins)
        else:  # too flat or too small to fit a flank on this side: not read
            slope, intercept, angle = np.nan, np.nan, np.nan
        sides.append(SideProfile(math.degrees(2 * np.pi * (s + 0.5) / n_sides), centres, height - plate_z,
                                 toe, float(intercept), float(slope), angle))
    angles = [sd.angle_deg for sd in sides]
    toe_mean = float(np.mean([sd.toe_radius_m for sd in sides]))
    height = float(top.max() - plate_z)
    finite = [a for a in angles if np.isfinite(a)]
    mean = float(np.mean(finite)) if finite else float("nan")
    sd = float(np.std(finite, ddof=1)) if len(finite) > 1 else float("nan")
    cone = math.degrees(math.atan(height / toe_mean)) if toe_mean > 0 else float("nan")
    rise, run = height - toe_height_diameters * d, toe_mean - 0.5 * dr
    chord = math.degrees(math.atan(rise / run)) if rise >= min_chord_diameters * d and run > 0 else float("nan")
    return PileAngle(mean, angles, sd, cone, height, toe_mean, d, chord_angle_deg=chord, sides=sides)


def _cliff_angle(r, radius, top, r_max, z_lo, z_hi, dz, min_levels) -> float:
    """Angle of a steep flank from the pile's silhouette: at heights z from z_lo to z_hi, every
    dz, the outermost extent r + R of the particles (inside r_max) whose top reaches z; a line
    r = a + m z through those levels gives atan(-1/m), 90 deg for a vertical wall (an overhang
    is read as vertical too). nan with fewer than `min_levels` levels."""
    levels = np.arange(z_lo, z_hi, dz)
    inside = r <= r_max
    outer = [float(np.max((r + radius)[inside & (top >= z)], initial=-np.inf)) for z in levels]
    ok = np.isfinite(outer)
    if ok.sum() < min_levels:
        return float("nan")
    m, _ = np.polyfit(levels[ok], np.asarray(outer)[ok], 1)
    return min(90.0, math.degrees(math.atan2(1.0, -m)))


def profile_curvature(pile: PileAngle, fit_lo: float = 0.2, fit_hi: float = 0.8) -> float:
    """Curvature (1/m) of the pile's generatrix: one quadratic h = a + b r + c r^2 fitted by
    least squares to the surface bins of every side in [fit_lo, fit_hi] x that side's toe
    radius (the window of the flank fit), evaluated at the window's mean radius as
    kappa = 2c / (1 + h'^2)^1.5. Positive: the flank is concave (steep near the top, flattening
    towards the toe); negative: convex (a rounded, domed pile); about 0 for a straight cone.
    nan when fewer than four bins lie in the windows."""
    if not (0.0 <= fit_lo < fit_hi <= 1.0):
        raise ValueError(f"fit window [{fit_lo}, {fit_hi}] must satisfy 0 <= lo < hi <= 1 (fractions of the toe radius)")
    r_all, h_all = [], []
    for side in pile.sides:
        sel = ((side.radius_m >= fit_lo * side.toe_radius_m) & (side.radius_m <= fit_hi * side.toe_radius_m)
               & np.isfinite(side.height_m))
        r_all.append(side.radius_m[sel])
        h_all.append(side.height_m[sel])
    r, h = (np.concatenate(r_all), np.concatenate(h_all)) if r_all else (np.zeros(0), np.zeros(0))
    if len(r) < 4 or np.ptp(r) == 0.0:
        return float("nan")
    c, b, _ = np.polyfit(r, h, 2)
    r_mid = float(np.mean(r))
    slope = b + 2.0 * c * r_mid
    return float(2.0 * c / (1.0 + slope * slope) ** 1.5)
