"""Seed 003 (vibrating silo): Janssen saturation, Beverloo fit, Torricelli-vs-Beverloo
regime, mass carried by bottom and walls, wall-induced shear rate, and the box-size
study (the seed's Figs. 9-10).

The scenario interface (:mod:`analysis.scenario`): :data:`PAPER`, :data:`HEADLINES`,
:func:`analyze_run` (one run record -> one flat dict), :func:`summarize` (every case ->
numbers + report rows) and :data:`STUDIES` (``box_size``).  Pure code: numpy on arrays
in SI units; :mod:`analysis.pipeline` reads the runs and writes the files, and
:mod:`analysis.figures.vibrating_silo` draws the figures from the run records with the
functions of this module (:func:`run_series`, :func:`janssen_sets`, :func:`beverloo_fits`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit

from analysis import discharge
from analysis.paper import PaperClaim, PaperRange, PaperValue, row
from analysis.scenario import Headline, Study, Summary
from analysis.timeseries import moving_average
from silolib.constants import GRAVITY
from silolib.params.vibrating_silo import VibratingSiloParams

SEED = "seed 003"

#: the parameter set's defaults (the seed's values): the "base" runs of the report are the
#: ones at the default restitution, grain friction and box, with friction on the walls
DEFAULTS = VibratingSiloParams()

TORRICELLI_EXPONENT_THRESHOLD = 0.25  # n in W ∝ M_in^n above which a discharge is "torricelli"
TORRICELLI_SIGNIFICANCE = 3.0         # ... and n above this many standard errors
HYDROSTATIC_TOLERANCE = 0.10          # |M_app/M − 1| below which a column counts as hydrostatic
REGIME_WINDOW = (0.05, 0.6)           # fractions of the bed mass discharged used for regime / rate
SETTLED_FRACTION = 0.3                # M_app of a pour batch: mean over its last 30 % of time
WALL_RECOVERY_THRESHOLD = 0.05        # rise of the wall-borne mass fraction on opening = "walls recover weight"
AVERAGING_CYCLES = 15                 # seed Sec. IV: flow rates "averaged over 15 cycles"
STATIC_AVERAGING_S = 0.1              # running-mean window of a static run [s]
MAX_AVERAGING_S = 0.3                 # the running-mean window never exceeds this [s]
STATIC_PERIOD_S = 0.05                # "period" of a static run for the averaging window [s]
PRE_OPEN_FRACTION = 0.3              # mass on bottom / walls before opening: last 30 % of the stage after the fill
SHEAR_SKIP_FRACTION = 0.3            # wall shear rate: skip the first 30 % of the vibrating stage
FIG9_MAX_DISCHARGED = 0.9            # Fig. 9 curve: samples before 90 % of the bed has left

# ---------------------------------------------------------------------------------------
# the seed's values and claims (every number the report compares with)
# ---------------------------------------------------------------------------------------
_HYDROSTATIC_REASON = ("the seed gives no scatter; the batch-to-batch scatter of M_app/M of our "
                       "vibrating quick fill is 0.98-1.12 (docs/vibrating_silo.md), and ±0.10 still "
                       "separates a hydrostatic column from the still-filled 3.2 W column's 0.60")
_SHEAR_REASON = ("the seed's number is itself an estimate ('approximately four times the velocity of "
                 "the wall divided by the width'); ±25 %, the widest band the policy allows without a "
                 "written reason, is taken for the difference between that estimate and our measured "
                 "amplitude of dv_x/dx - dv_y/dy")

PAPER = {
    "janssen_static": PaperClaim(
        "with static walls M_app follows Janssen's law M_app = M_s (1 - exp(-M/M_s))",
        f"{SEED}, Sec. III and Fig. 2 (triangles; simulation: light gray line, Sec. IV)",
        "the fitted 1/M_s exceeds 2 standard errors (M_app bends below M) and M_app/M < 1 at the "
        "largest poured mass"),
    "hydrostatic_fill": PaperValue(
        1.0, "1", f"{SEED}, Sec. III and Fig. 2 (circles; simulation: dark gray line): M_app = M when "
                  "the walls vibrate at 20 Hz / 1.5 mm during the fill",
        tolerance=HYDROSTATIC_TOLERANCE, reason=_HYDROSTATIC_REASON),
    "bottom_before_open": PaperValue(
        1.0, "1", f"{SEED}, Sec. IV and Fig. 5: before the opening 'the mass is borne entirely by "
                  "the bottom' of the vibrated column",
        tolerance=HYDROSTATIC_TOLERANCE, reason=_HYDROSTATIC_REASON),
    "beverloo_C": PaperRange(
        0.55, 0.65, "1", f"{SEED}, Sec. I (Beverloo's law W = ζ ρ_B g^1/2 (D - k d)^5/2, ref. [7]) and "
                         "Fig. 4 (the seed's fitted values are printed only inside that figure; the "
                         "bracket is the literature's, ref. [6])",
        reason="literature range of the discharge coefficient"),
    "beverloo_k": PaperRange(
        1.0, 3.0, "1", f"{SEED}, Sec. I (Beverloo's law, ref. [7]); the bracket is the literature's, ref. [6]",
        reason="literature range of the empty-annulus coefficient"),
    "regime_static": PaperClaim(
        "beverloo", f"{SEED}, Sec. III and Figs. 3-4: with still walls 'the outflow is constant in time'",
        f"beverloo unless n in W ~ M_in^n exceeds {TORRICELLI_EXPONENT_THRESHOLD:g} and "
        f"{TORRICELLI_SIGNIFICANCE:g} se (then torricelli)"),
    "regime_frictionless": PaperClaim(
        "beverloo (only slightly bent)",
        f"{SEED}, Sec. IV and Fig. 7: with frictionless still walls 'the discharge deviates only "
        "slightly from a straight line'",
        f"beverloo unless n exceeds {TORRICELLI_EXPONENT_THRESHOLD:g} and {TORRICELLI_SIGNIFICANCE:g} se"),
    "regime_20Hz": PaperClaim(
        "beverloo", f"{SEED}, Sec. III ('the results are identical to the ones plotted in Fig. 3') and "
                    "Sec. IV, Fig. 5 (20 Hz / 1.5 mm)",
        f"beverloo unless n exceeds {TORRICELLI_EXPONENT_THRESHOLD:g} and {TORRICELLI_SIGNIFICANCE:g} se"),
    "regime_50Hz_3mm": PaperClaim(
        "torricelli", f"{SEED}, Sec. IV and Fig. 6 (50 Hz / 3 mm): 'the discharge is not constant, "
                      "following a Torricelli-like behavior'",
        f"torricelli when n exceeds {TORRICELLI_EXPONENT_THRESHOLD:g} and {TORRICELLI_SIGNIFICANCE:g} se"),
    "regime_50Hz_2mm": PaperClaim(
        "torricelli", f"{SEED}, Sec. IV and Fig. 9: 'the only two sets of data showing Torricelli-like "
                      "behavior are the ones obtained at 50 Hz with amplitudes 2 and 3 mm'",
        f"torricelli when n exceeds {TORRICELLI_EXPONENT_THRESHOLD:g} and {TORRICELLI_SIGNIFICANCE:g} se"),
    "wall_shear_rate_20Hz": PaperValue(
        8.0, "1/s", f"{SEED}, Sec. IV: 'at a frequency of 20 Hz and amplitude of 1.5 mm, this wall "
                    "induced shear rate is around 8 s^-1' (4 v_wall/W)",
        tolerance_rel=0.25, reason=_SHEAR_REASON),
    "wall_shear_rate_50Hz": PaperValue(
        38.0, "1/s", f"{SEED}, Sec. IV: 'at a frequency of 50 Hz and amplitude 3 mm, however, the wall "
                     "induced shear rate increases to 38 s^-1' (4 v_wall/W)",
        tolerance_rel=0.25, reason=_SHEAR_REASON),
    "walls_recover_20Hz": PaperClaim(
        "walls recover weight after opening",
        f"{SEED}, Sec. IV and Fig. 5: 'as soon as the hole is opened ... the walls receive part of "
        "the weight, reestablishing the Janssen's effect'",
        f"rise > {WALL_RECOVERY_THRESHOLD:g} of the wall-borne fraction of the mass inside = walls "
        "recover weight"),
    "walls_never_recover_50Hz": PaperClaim(
        "walls never recover weight",
        f"{SEED}, Sec. IV and Fig. 6 (50 Hz / 3 mm): 'the walls never recover weight'",
        f"rise > {WALL_RECOVERY_THRESHOLD:g} of the wall-borne fraction of the mass inside = walls "
        "recover weight"),
    "box_size_slower": PaperClaim(
        "lower in the larger box",
        f"{SEED}, Sec. IV and Fig. 9 caption: 'with the same vibration parameters, the flow rate in "
        "the large box is lower than the flow rate in the standard box' (0.15 m box, 50 Hz / 2 mm)",
        "ratio < 1"),
    "box_size_collapse": PaperValue(
        1.0, "1", f"{SEED}, Sec. IV and Fig. 10: the scaled rates (W - W_static)/(wall shear rate) "
                  "'collapse reasonably well'",
        tolerance=0.2,
        reason="the seed does not quantify 'reasonably well'; at equal bottom pressure our two boxes' "
               "scaled rates differ by 0-30 % (docs/vibrating_silo.md, box-size study), so ±0.2 on the "
               "ratio of their means is a loose test"),
}

#: which regime claim a (frequency [Hz], amplitude [m]) case is compared with
REGIME_CLAIMS = {(0.0, 0.0): "regime_static", (20.0, 0.0015): "regime_20Hz",
                 (50.0, 0.003): "regime_50Hz_3mm", (50.0, 0.002): "regime_50Hz_2mm"}
#: the wall shear-rate values by (frequency [Hz], amplitude [m])
SHEAR_VALUES = {(20.0, 0.0015): "wall_shear_rate_20Hz", (50.0, 0.003): "wall_shear_rate_50Hz"}
#: walls after opening: (f, A) -> (claim or None, does the seed say the walls recover weight)
WALL_CLAIMS = {(20.0, 0.0015): ("walls_recover_20Hz", True),
               (50.0, 0.003): ("walls_never_recover_50Hz", False),
               (0.0, 0.0): (None, None)}

HEADLINES = (
    Headline("flow_rate_kg_per_s", "discharge rate W", "kg/s"),
    Headline("janssen_ratio_top", "M_app/M after the last pour batch", "1"),
    Headline("apparent_over_bed_before_open", "bottom mass / bed before opening", "1"),
    Headline("wall_shear_rate_per_s", "measured wall shear rate", "1/s"),
)


def _arr(name, x):
    a = np.asarray(x, float).ravel()
    if a.size == 0:
        raise ValueError(f"{name}: empty")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


# ---------------------------------------------------------------------------------------
# Janssen
# ---------------------------------------------------------------------------------------
def janssen_apparent_mass(poured_mass, saturation_mass):
    """Janssen's apparent mass on the bottom, M_app = M_s (1 − exp(−M/M_s)) [kg].

    Parameters
    ----------
    poured_mass : array_like [kg]  mass M in the silo.
    saturation_mass : float [kg]   M_s; ``inf`` gives the hydrostatic M_app = M.

    Notes
    -----
    Janssen (1895); Sperl, Granular Matter 8 (2006) for the history.  With the
    screening length λ = W / (4 K μ_w) of a square silo of side W, M_s = ρ_B W² λ.
    """
    M = np.asarray(poured_mass, float)
    if not saturation_mass > 0:
        raise ValueError(f"saturation_mass: must be > 0 kg, got {saturation_mass!r}")
    if math.isinf(saturation_mass):
        return M.copy()
    return saturation_mass * -np.expm1(-M / saturation_mass)


def _janssen_inverse(M, b):
    """M_app with b = 1/M_s [1/kg]; continuous through b = 0 (hydrostatic)."""
    x = b * M
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, M * (1 - 0.5 * x), M * -np.expm1(-safe) / safe)


@dataclass(frozen=True)
class JanssenFit:
    """Fit of M_app = M_s (1 − e^{−M/M_s}).

    saturation_mass_kg, saturation_mass_se_kg : M_s and its standard error [kg]
        (inf / nan when the data are hydrostatic: 1/M_s compatible with 0).
    inverse_saturation_per_kg, inverse_se_per_kg : b = 1/M_s, the fitted parameter [1/kg].
    ratio_at_max : M_app / M at the largest poured mass [1].
    hydrostatic : True if |ratio_at_max − 1| ≤ ``HYDROSTATIC_TOLERANCE``.
    rms_residual_kg : rms of M_app − fit [kg].
    """

    saturation_mass_kg: float
    saturation_mass_se_kg: float
    inverse_saturation_per_kg: float
    inverse_se_per_kg: float
    ratio_at_max: float
    hydrostatic: bool
    rms_residual_kg: float
    n_points: int


def fit_janssen(poured_mass, apparent_mass, tolerance: float = HYDROSTATIC_TOLERANCE) -> JanssenFit:
    """Least-squares fit of Janssen's law to (M, M_app) pairs [kg, kg].

    The parameter fitted is b = 1/M_s ≥ 0 (so a hydrostatic column, b = 0, is inside the
    model); M_s = 1/b and se(M_s) = se(b)/b² (delta method; scipy ``curve_fit``).
    The point (0, 0) is implied by the model and need not be given.
    """
    M = _arr("poured_mass", poured_mass)
    Ma = _arr("apparent_mass", apparent_mass)
    if M.shape != Ma.shape:
        raise ValueError("apparent_mass: must have the length of poured_mass")
    if np.any(M < 0):
        raise ValueError("poured_mass: must be >= 0 kg")
    if len(M) < 2:
        raise ValueError("poured_mass: need at least 2 points")
    k = int(np.argmax(M))
    ratio = float(Ma[k] / M[k]) if M[k] > 0 else float("nan")
    b0 = 1.0 / max(M.max(), 1e-300)
    popt, pcov = curve_fit(_janssen_inverse, M, Ma, p0=[b0], bounds=(0.0, np.inf), maxfev=20000)
    b = float(popt[0])
    b_se = float(np.sqrt(pcov[0, 0])) if np.isfinite(pcov[0, 0]) else float("nan")
    resid = Ma - _janssen_inverse(M, b)
    if b <= 0 or (np.isfinite(b_se) and b < 2 * b_se):
        Ms, Ms_se = math.inf, math.nan
    else:
        Ms, Ms_se = 1.0 / b, b_se / b ** 2
    return JanssenFit(Ms, Ms_se, b, b_se, ratio, bool(abs(ratio - 1) <= tolerance),
                      float(np.sqrt(np.mean(resid ** 2))), len(M))


def batch_apparent_mass(t, bottom_force_z, batch_end_times, batch_duration_s: float,
                        fraction: float = SETTLED_FRACTION, period_s: float = 0.0):
    """Apparent mass [kg] at the end of each pour batch: −F_z/g averaged over the last
    ``fraction`` of each batch's time (a vibrating column is averaged over several cycles).

    Parameters
    ----------
    t : array [s]; bottom_force_z : array [N] (z force on bottom + lid, negative = down).
    batch_end_times : array [s]; batch_duration_s : float [s].
    period_s : float [s]  vibration period; > 0 rounds the window to whole periods (≥ 1).
    """
    t = _arr("t", t)
    fz = _arr("bottom_force_z", bottom_force_z)
    window = fraction * batch_duration_s
    if period_s > 0:
        window = max(1, math.floor(window / period_s + 1e-9)) * period_s
    out = []
    for te in np.atleast_1d(batch_end_times):
        sel = (t > te - window) & (t <= te + 1e-9)
        out.append(float(-fz[sel].mean() / GRAVITY) if sel.any() else float("nan"))
    return np.array(out)


# ---------------------------------------------------------------------------------------
# Beverloo
# ---------------------------------------------------------------------------------------
def beverloo_rate(orifice_diameter, C, k, bulk_density, grain_diameter, g: float = GRAVITY):
    """Beverloo's mass flow rate W = C ρ_B √g (D − k d)^{5/2} [kg/s] (circular orifice).

    Parameters
    ----------
    orifice_diameter : array_like [m]  D.
    C : float [1]  discharge coefficient (literature 0.55–0.65).
    k : float [1]  empty-annulus coefficient (literature 1–3).
    bulk_density : float [kg/m^3]  ρ_B; grain_diameter : float [m]  d.

    Notes
    -----
    Beverloo, Leniger & van de Velde, Chem. Eng. Sci. 15 (1961) 260; zero for D ≤ k d.
    """
    D = np.asarray(orifice_diameter, float)
    return C * bulk_density * math.sqrt(g) * np.clip(D - k * grain_diameter, 0.0, None) ** 2.5


@dataclass(frozen=True)
class BeverlooFit:
    """C and k of Beverloo's law with standard errors (scipy curve_fit covariance)."""

    C: float
    C_se: float
    k: float
    k_se: float
    n_points: int
    rms_relative_residual: float


def fit_beverloo(orifice_diameter, flow_rate, bulk_density: float, grain_diameter: float,
                 g: float = GRAVITY) -> BeverlooFit:
    """Fit C, k of W = C ρ_B √g (D − k d)^{5/2} to flow rates [kg/s] at orifices D [m].

    Linearised start: W^{2/5} is linear in D (slope (C ρ_B √g)^{2/5}, root k d); then
    a weighted (relative errors) nonlinear least-squares fit.  Needs ≥ 3 orifices.
    """
    D = _arr("orifice_diameter", orifice_diameter)
    W = _arr("flow_rate", flow_rate)
    if D.shape != W.shape:
        raise ValueError("flow_rate: must have the length of orifice_diameter")
    if len(np.unique(D)) < 3:
        raise ValueError("orifice_diameter: need at least 3 different orifices to fit C and k")
    if np.any(W <= 0):
        raise ValueError("flow_rate: must be > 0 kg/s")
    if not (bulk_density > 0 and grain_diameter > 0):
        raise ValueError("bulk_density, grain_diameter: must be > 0")
    y = W ** 0.4
    slope, icpt = np.polyfit(D, y, 1)
    pref = bulk_density * math.sqrt(g)
    C0 = max(slope, 1e-12) ** 2.5 / pref
    k0 = -icpt / slope / grain_diameter if slope > 0 else 1.5

    def model(DD, C, k):
        return beverloo_rate(DD, C, k, bulk_density, grain_diameter, g)

    popt, pcov = curve_fit(model, D, W, p0=[C0, k0], sigma=W, maxfev=20000)
    err = np.sqrt(np.diag(pcov)) if np.all(np.isfinite(pcov)) else np.array([np.nan, np.nan])
    rel = (W - model(D, *popt)) / W
    return BeverlooFit(float(popt[0]), float(err[0]), float(popt[1]), float(err[1]), len(D),
                       float(np.sqrt(np.mean(rel ** 2))))


BEVERLOO_FIXED_K = 1.5   # the customary k of spheres (Beverloo et al. 1961; Nedderman 1992: 1.4-1.6)


@dataclass(frozen=True)
class BeverlooFixedK:
    """C of Beverloo's law with k held fixed, its standard error, and the fit quality."""

    C: float
    C_se: float
    k: float
    n_points: int
    rms_relative_residual: float


def fit_beverloo_fixed_k(orifice_diameter, flow_rate, bulk_density: float, grain_diameter: float,
                         k: float = BEVERLOO_FIXED_K, g: float = GRAVITY) -> BeverlooFixedK:
    """C of W = C ρ_B √g (D − k d)^{5/2} with ``k`` fixed [1], weighted by relative errors.

    With x_i = ρ_B √g (D_i − k d)^{5/2} the model is W = C x: the relative-error least
    squares give C = Σ(x/W) / Σ(x/W)² and se(C) from the residual variance with n − 1
    degrees of freedom.  Needs ≥ 2 orifices, each larger than k d.
    """
    if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
        raise ValueError(f"k: the fixed Beverloo k must be > 0, got {k!r}")
    D = _arr("orifice_diameter", orifice_diameter)
    W = _arr("flow_rate", flow_rate)
    if D.shape != W.shape:
        raise ValueError("flow_rate: must have the length of orifice_diameter")
    if len(D) < 2:
        raise ValueError("orifice_diameter: need at least 2 orifices for C and its standard error")
    if np.any(W <= 0):
        raise ValueError("flow_rate: must be > 0 kg/s")
    if np.any(D <= k * grain_diameter):
        raise ValueError(f"orifice_diameter: every orifice must exceed k d = {k * grain_diameter:.4g} m")
    x = bulk_density * math.sqrt(g) * (D - k * grain_diameter) ** 2.5
    u = x / W                                   # W/W = 1 = C u + relative error
    C = float(np.sum(u) / np.sum(u ** 2))
    rel = 1.0 - C * u
    s2 = float(np.sum(rel ** 2)) / (len(D) - 1)
    return BeverlooFixedK(C, float(math.sqrt(s2 / np.sum(u ** 2))), float(k), len(D),
                          float(np.sqrt(np.mean(rel ** 2))))


def beverloo_confidence_region(orifice_diameter, flow_rate, bulk_density: float, grain_diameter: float,
                               fit: BeverlooFit, level: float = 0.95, n_grid: int = 121,
                               span_se: float = 4.0, g: float = GRAVITY):
    """The joint (C, k) confidence region of a free Beverloo fit: the set where the
    relative residual sum of squares S(C, k) ≤ S_min (1 + p/(n − p) F_{p, n−p}(level))
    (Beale 1960; Draper & Smith, Applied Regression Analysis, Sec. 24), p = 2.

    Returns (C grid [1], k grid [1], S/S_min on the grid (n_grid x n_grid), the contour
    level of S/S_min).  The grid spans ±``span_se`` standard errors of each parameter.
    Needs n ≥ 3 orifices (n − p ≥ 1)."""
    from scipy.stats import f as f_dist
    D = _arr("orifice_diameter", orifice_diameter)
    W = _arr("flow_rate", flow_rate)
    n, p = len(D), 2
    if n <= p:
        raise ValueError(f"orifice_diameter: a joint region of (C, k) needs at least {p + 1} orifices, got {n}")
    if not (0 < level < 1):
        raise ValueError(f"level: must lie in (0, 1), got {level!r}")

    def S(C, k):
        return np.sum(((W - beverloo_rate(D, C, k, bulk_density, grain_diameter, g)) / W) ** 2)

    s_min = max(S(fit.C, fit.k), 1e-300)
    cse = fit.C_se if np.isfinite(fit.C_se) and fit.C_se > 0 else 0.2 * abs(fit.C)
    kse = fit.k_se if np.isfinite(fit.k_se) and fit.k_se > 0 else 0.2 * abs(fit.k)
    Cg = np.linspace(fit.C - span_se * cse, fit.C + span_se * cse, n_grid)
    kg = np.linspace(fit.k - span_se * kse, fit.k + span_se * kse, n_grid)
    ratio = np.array([[S(C, k) / s_min for C in Cg] for k in kg])
    contour = 1.0 + p / (n - p) * float(f_dist.ppf(level, p, n - p))
    return Cg, kg, ratio, contour


# ---------------------------------------------------------------------------------------
# discharge regime (from the data, not from the label)
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Regime:
    """Discharge regime from W ∝ M_in^n (local flow rate against the mass still inside).

    exponent, exponent_se : n and its standard error (0: Beverloo, constant rate; 0.5:
        Torricelli, W ∝ √H ∝ √(bottom pressure)).
    regime : "torricelli" if n > ``TORRICELLI_EXPONENT_THRESHOLD`` (and significant) else "beverloo".
    rate_ratio : flow rate in the second half of the window / first half [1].
    """

    regime: str
    exponent: float
    exponent_se: float
    rate_ratio: float
    n_bins: int


def local_flow_rate(t, discharged, n_bins: int, lo: float, hi: float, total: float):
    """Flow rates [kg/s] over equal-mass bins of the discharge between the fractions
    ``lo`` and ``hi`` of ``total`` [kg]: bin i runs from m_i to m_{i+1}, rate = Δm/Δt.
    Returns (rate, mean mass discharged in the bin [kg], bin mid-time [s])."""
    t = _arr("t", t)
    m = _arr("discharged", discharged)
    edges = np.linspace(lo * total, hi * total, n_bins + 1)
    if m.max() < edges[-1]:
        raise ValueError(f"discharged: only {m.max():.4g} kg left, less than {hi:.0%} of {total:.4g} kg")
    te = np.interp(edges, np.maximum.accumulate(m), t)
    dt = np.diff(te)
    if np.any(dt <= 0):
        raise ValueError("discharged: not increasing over the window")
    return np.diff(edges) / dt, 0.5 * (edges[1:] + edges[:-1]), 0.5 * (te[1:] + te[:-1])


def classify_regime(t, discharged, bed_mass: float, window=REGIME_WINDOW, n_bins: int = 8,
                    threshold: float = TORRICELLI_EXPONENT_THRESHOLD,
                    significance: float = TORRICELLI_SIGNIFICANCE) -> Regime:
    """Beverloo (constant rate) or Torricelli (rate decaying with the head) from m_out(t).

    Parameters
    ----------
    t : array [s]; discharged : array [kg] cumulative mass out; bed_mass : float [kg].
    window : fractions of ``bed_mass`` discharged used (start-up and the shallow end,
        where even a Beverloo flow slows, are excluded).

    Notes
    -----
    Fits log W = a + n log M_in with M_in = bed_mass − m_out the mass still inside
    (∝ head H and bottom pressure in a hydrostatic column).  Torricelli: n = 1/2.
    "torricelli" needs n > ``threshold`` and n > ``significance`` × se(n) (the bin rates
    are noisy, and se(n) grows when few grains left, i.e. for a narrow window).
    """
    lo, hi = window
    W, m_mid, _ = local_flow_rate(t, discharged, n_bins, lo, hi, bed_mass)
    M_in = bed_mass - m_mid
    A = np.c_[np.log(M_in), np.ones_like(M_in)]
    coef, *_ = np.linalg.lstsq(A, np.log(W), rcond=None)
    resid = np.log(W) - A @ coef
    dof = max(len(W) - 2, 1)
    cov = float(resid @ resid) / dof * np.linalg.inv(A.T @ A)
    n = float(coef[0])
    half = len(W) // 2
    ratio = float(W[half:].mean() / W[:half].mean())
    se = float(np.sqrt(cov[0, 0]))
    torricelli = n > threshold and n > significance * se
    return Regime("torricelli" if torricelli else "beverloo", n, se, ratio, len(W))


def analysis_window(discharged_fraction: float, window=REGIME_WINDOW, min_width: float = 0.2):
    """Fractions of the bed discharged used for the flow rate and the regime: ``window``
    cut at 95 % of what actually left (a run stopped early by its time limit); None if
    narrower than ``min_width``."""
    lo, hi = window
    hi = min(hi, 0.95 * discharged_fraction)
    return (lo, hi) if hi - lo >= min_width else None


# ---------------------------------------------------------------------------------------
# shear rates, bulk density, bottom / wall masses
# ---------------------------------------------------------------------------------------
def oscillation_amplitude(x):
    """Amplitude of an oscillating signal from its rms about the mean: √2 · rms (exact for a
    sinusoid sampled at phases not locked to it) [units of x]."""
    a = _arr("x", x)
    return float(math.sqrt(2.0) * np.std(a))


def wall_shear_rate_estimate(frequency_Hz: float, amplitude_m: float, box_width_m: float) -> float:
    """Seed 003's estimate of the wall-induced shear rate, 4 v_wall / W with v_wall = 2π f A [1/s]."""
    return 4.0 * 2 * math.pi * frequency_Hz * amplitude_m / box_width_m


def band_shear_rate(profile_x, profile_y, edges, band_width_m: float):
    """Pure shear rate of the grains next to the vibrating walls [1/s], one value per sample.

    Parameters
    ----------
    profile_x, profile_y : arrays (n_samples, n_bins) [m/s]  mean v_x of the grains in each
        x-bin and mean v_y in each y-bin across the box (NaN: empty bin).
    edges : array (n_bins + 1,) [m]  bin edges across the box, from −W/2 to W/2.
    band_width_m : float [m]  width of the band next to each wall (whole bins, ≥ one bin,
        ≤ W/2).

    Notes
    -----
    For each axis the velocity of the band next to the + wall minus that of the band next
    to the − wall, over the distance between the two bands' centres: the velocity gradient
    across the box measured where the walls shear the grains.  γ̇ = ∂v_x/∂x − ∂v_y/∂y, as
    the seed's estimate 4 v_wall / W (opposite walls at ±v_wall, neighbouring walls in
    opposite phase, a linear profile to 0 at the centre: each gradient is 2 v_wall / W).
    """
    edges = _arr("edges", edges)
    px = np.atleast_2d(np.asarray(profile_x, float))
    py = np.atleast_2d(np.asarray(profile_y, float))
    nb = len(edges) - 1
    if px.shape[-1] != nb or py.shape != px.shape:
        raise ValueError(f"profile_x, profile_y: need (n_samples, {nb}) arrays of the same shape, "
                         f"got {px.shape} and {py.shape}")
    width = float(edges[-1] - edges[0])
    bin_w = width / nb
    if not (band_width_m >= bin_w * (1 - 1e-9)):
        raise ValueError(f"band_width_m: {band_width_m!r} m is narrower than one profile bin ({bin_w:.4g} m)")
    if band_width_m > 0.5 * width * (1 + 1e-9):
        raise ValueError(f"band_width_m: {band_width_m:.4g} m is wider than half the box ({0.5 * width:.4g} m)")
    k = int(round(band_width_m / bin_w))
    centres = 0.5 * (edges[1:] + edges[:-1])
    span = float(np.mean(centres[-k:]) - np.mean(centres[:k]))
    with warnings.catch_warnings():     # a band with every bin empty gives NaN, on purpose
        warnings.simplefilter("ignore", RuntimeWarning)
        gx = (np.nanmean(px[:, -k:], axis=1) - np.nanmean(px[:, :k], axis=1)) / span
        gy = (np.nanmean(py[:, -k:], axis=1) - np.nanmean(py[:, :k], axis=1)) / span
    return gx - gy


def gravity_shear_rate(flow_rate, bulk_density: float, orifice_diameter: float) -> float:
    """Gravity-induced shear rate ≈ outflow velocity / orifice radius [1/s], with the
    outflow velocity W / (ρ_B π D²/4) (seed 003, section IV)."""
    v = flow_rate / (bulk_density * math.pi * orifice_diameter ** 2 / 4)
    return float(v / (0.5 * orifice_diameter))


def solid_fraction_slice(positions, radii, box_width: float, z_lo: float, z_hi: float) -> float:
    """Solid fraction [1] of the grains with centres in z_lo < z < z_hi in a square box
    of side ``box_width`` (grain volumes counted whole; slice ≫ d)."""
    z = np.asarray(positions, float)[:, 2]
    r = np.asarray(radii, float)
    sel = (z > z_lo) & (z < z_hi)
    if z_hi <= z_lo:
        raise ValueError("z_hi: must exceed z_lo")
    return float(np.sum(4 / 3 * np.pi * r[sel] ** 3) / (box_width ** 2 * (z_hi - z_lo)))


# ---------------------------------------------------------------------------------------
# one run -> numbers
# ---------------------------------------------------------------------------------------
def _is_vibrating(p) -> bool:
    return p["frequency_Hz"] > 0 and p["amplitude_m"] > 0


def averaging_window_s(params: dict, attrs: dict) -> float:
    """Running-mean window [s] of the bottom / wall forces of a run: 15 vibration cycles
    (seed Sec. IV) or 0.1 s for static walls, at least 0.1 s, at most a quarter of the
    stage before the opening and 0.3 s."""
    vib = _is_vibrating(params)
    period = 1.0 / params["frequency_Hz"] if vib else STATIC_PERIOD_S
    window = max(STATIC_AVERAGING_S, AVERAGING_CYCLES * period) if vib else STATIC_AVERAGING_S
    t_open = float(attrs["outlet_open_time_s"])
    return min(window, 0.25 * (t_open - (attrs["vibration_start_s"] if vib else 0.0)) + 1e-9, MAX_AVERAGING_S)


def _vertical_forces(run):
    """(z force on bottom + lid [N], summed z force on the 8 panels [N]) of a run."""
    ts = run.time_series
    fz_bottom = ts["bottom_force"].data[:, 2]
    panels = [n for n in ts if n.startswith("force_panel_")]
    fz_walls = np.sum([ts[n].data[:, 2] for n in panels], axis=0) if panels else np.zeros_like(run.time)
    return fz_bottom, fz_walls


def run_series(run) -> dict:
    """The curves of one run the figures draw (pure: run record in, arrays out).

    t_s : time since the opening [s]; bottom_mass_kg, wall_mass_kg : −F_z/g of the bottom
    plate (+ lid) and of the 8 panels, running mean over :func:`averaging_window_s` [kg];
    discharged_kg : recorded discharged mass [kg]; discharge_t_s, discharge_m_kg : the
    cumulative discharge from the exit log [s, kg]; fig9_pressure_Pa,
    fig9_flow_rate_kg_per_s : bottom pressure on the plate inside the walls and the flow
    rate (derivative of the smoothed discharged mass), away from both ends of the record
    and before 90 % of the bed has left (seed Fig. 9).
    """
    p, a, ts = run.params, run.attrs, run.time_series
    t = run.time
    t_open = float(a["outlet_open_time_s"])
    bed = float(a["bed_mass_kg"])
    window = averaging_window_s(p, a)
    fz_bottom, fz_walls = _vertical_forces(run)
    sm = moving_average(t, -fz_bottom / GRAVITY, window)
    sw = moving_average(t, -fz_walls / GRAVITY, window)
    out_m = ts["discharged_mass"].data
    tt, mm = discharge.cumulative_discharge(run.fields["exit_time"].data, run.fields["exit_mass"].data, t_open)
    # pressure on the plate inside the walls (the mesh's plate also has the overhang strip)
    plate = p["box_width_m"] ** 2 - math.pi / 4 * p["orifice_diameter_m"] ** 2
    dm = np.gradient(moving_average(t, out_m, window), t)
    # away from both ends of the record: the running mean is one-sided there
    after = (t > t_open + window) & (t < t[-1] - window) & (out_m < FIG9_MAX_DISCHARGED * bed)
    return dict(t_s=t - t_open, bottom_mass_kg=sm, wall_mass_kg=sw, discharged_kg=out_m,
                mass_in_silo_kg=ts["mass_in_silo"].data, discharge_t_s=tt, discharge_m_kg=mm,
                fig9_pressure_Pa=sm[after] * GRAVITY / plate, fig9_flow_rate_kg_per_s=dm[after])


def _finite_or_none(x):
    return x if (isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)) else None


def _json_flat(d: dict) -> dict:
    """NaN / inf -> None, numpy numbers -> Python numbers, arrays and tuples -> lists."""
    def clean(v):
        if isinstance(v, (np.ndarray, list, tuple)):
            return [clean(x) for x in np.asarray(v, float).tolist()]
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float):
            return _finite_or_none(v)
        return v
    return {k: clean(v) for k, v in d.items()}


#: width of the band next to each wall in which the near-wall shear rate is measured [m]: one
#: profile bin of the scene (W / 10 = 10 mm in the 0.1 m box, about one coarse grain)
NEAR_WALL_BAND_FRACTION_OF_W = 0.1


def _shear_rates_where_the_walls_act(run, sel) -> dict:
    """Amplitudes (√2 rms over the samples ``sel``) of the near-wall band shear rate and of
    the lower-half affine shear rate [1/s]; None for runs recorded without those series."""
    ts, out = run.time_series, {}
    if "velocity_profile_x" in ts and "profile_bin_edges" in run.fields and sel.sum() > 5:
        edges = run.fields["profile_bin_edges"].data
        band = NEAR_WALL_BAND_FRACTION_OF_W * float(edges[-1] - edges[0])
        g = band_shear_rate(ts["velocity_profile_x"].data[sel], ts["velocity_profile_y"].data[sel], edges, band)
        g = g[np.isfinite(g)]
        out["wall_shear_rate_near_wall_per_s"] = oscillation_amplitude(g) if len(g) > 5 else None
        out["near_wall_band_m"] = band
    else:
        out["wall_shear_rate_near_wall_per_s"] = None
    if "wall_shear_rate_lower_half" in ts and sel.sum() > 5:
        out["wall_shear_rate_lower_half_per_s"] = oscillation_amplitude(ts["wall_shear_rate_lower_half"].data[sel])
    else:
        out["wall_shear_rate_lower_half_per_s"] = None
    return out


def analyze_run(run) -> dict:
    """One run record -> its numbers (pure: record in, flat dict out; NaN becomes None).

    Keys: the run's physics parameters the report selects on (frequency_Hz, amplitude_m,
    orifice_diameter_m, friction_wall, friction_grain, restitution_normal,
    vibrate_during_fill, n_grains, grain_diameter_m, box_width_m); bed_mass_kg; the
    Janssen data pour_mass_kg / pour_apparent_mass_kg (lists, one per pour batch [kg]) and
    janssen_ratio_top (their last ratio); bottom / wall mass before the opening and
    apparent_over_bed_before_open; solid fraction, bulk density and column height of the
    poured column; flow rate (± se) and regime (exponent n ± se) over
    :func:`analysis_window`; measured and estimated wall shear rates, gravity shear rate;
    wall-borne fractions before opening and during the discharge; overlaps; the
    run basics (state_id, cpu_time_s, particle_steps, blocked).
    """
    p, a, ts = run.params, run.attrs, run.time_series
    t = run.time
    fz_bottom, fz_walls = _vertical_forces(run)
    t_open = float(a["outlet_open_time_s"])
    vib = _is_vibrating(p)
    period = 1.0 / p["frequency_Hz"] if vib else STATIC_PERIOD_S
    pour_t = np.asarray(run.fields["pour_end_time"].data, float)
    pour_m = np.asarray(run.fields["pour_end_mass"].data, float)
    m_app = batch_apparent_mass(t, fz_bottom, pour_t, p["pour_increment_time_s"],
                                period_s=period if (vib and p["vibrate_during_fill"]) else 0.0)
    # before opening: mass on bottom / walls over the last 30 % of the stage after the fill
    pre = (t > t_open - PRE_OPEN_FRACTION * (t_open - pour_t[-1])) & (t <= t_open)
    bed = float(a["bed_mass_kg"])
    bottom_pre = float(-fz_bottom[pre].mean() / GRAVITY) if pre.any() else float("nan")
    walls_pre = float(-fz_walls[pre].mean() / GRAVITY) if pre.any() else float("nan")
    out = dict(frequency_Hz=p["frequency_Hz"], amplitude_m=p["amplitude_m"],
               orifice_diameter_m=p["orifice_diameter_m"], friction_wall=p["friction_wall"],
               friction_grain=p["friction_grain"], restitution_normal=p["restitution_normal"],
               vibrate_during_fill=bool(p["vibrate_during_fill"]), n_grains=int(p["n_grains"]),
               grain_diameter_m=p["grain_diameter_m"], box_width_m=p["box_width_m"], bed_mass_kg=bed,
               pour_mass_kg=pour_m, pour_apparent_mass_kg=m_app,
               janssen_ratio_top=float(m_app[-1] / pour_m[-1]) if len(pour_m) and pour_m[-1] > 0 else None,
               bottom_mass_before_open_kg=bottom_pre, wall_mass_before_open_kg=walls_pre,
               apparent_over_bed_before_open=bottom_pre / bed if bed > 0 else float("nan"),
               state_id=run.state_id, cpu_time_s=float(a["cpu_time_s"]),
               particle_steps=float(a["particle_steps"]), blocked=bool(a["blocked"]))
    # bulk density of the poured (still) column: a vibrated column at opening may be fluidized
    key = "fill_positions" if "fill_positions" in run.fields else "initial_positions"
    pos, rad = run.fields[key].data, run.fields[key.replace("positions", "radii")].data
    h_top = float(np.max(pos[:, 2] + rad)) if len(rad) else 0.0
    phi = solid_fraction_slice(pos, rad, p["box_width_m"], 0.2 * h_top, 0.7 * h_top) if len(rad) > 10 else float("nan")
    rho_b = phi * p["grain_density_kg_m3"]
    out.update(solid_fraction=phi, bulk_density_kg_m3=rho_b, column_height_m=h_top)
    tt, mm = discharge.cumulative_discharge(run.fields["exit_time"].data, run.fields["exit_mass"].data, t_open)
    window = analysis_window(mm[-1] / bed if bed > 0 else 0.0)
    out["analysis_window"] = list(window) if window is not None else None
    try:
        if window is None:
            raise ValueError(f"only {mm[-1] / bed:.0%} of the bed discharged")
        fr = discharge.mass_flow_rate(tt, mm, bed, window=window)
        out["flow_rate_kg_per_s"], out["flow_rate_se_kg_per_s"] = fr.rate_kg_per_s, fr.rate_se_kg_per_s
    except ValueError:
        out["flow_rate_kg_per_s"], out["flow_rate_se_kg_per_s"] = float("nan"), float("nan")
    try:
        if window is None:
            raise ValueError(f"only {mm[-1] / bed:.0%} of the bed discharged")
        reg = classify_regime(tt, mm, bed, window=window)
        out.update(regime=reg.regime, regime_exponent=reg.exponent, regime_exponent_se=reg.exponent_se,
                   rate_ratio_late_early=reg.rate_ratio)
    except ValueError as e:
        out.update(regime="undetermined", regime_exponent=float("nan"), regime_exponent_se=float("nan"),
                   rate_ratio_late_early=float("nan"), regime_note=str(e))
    # measured wall shear rate: amplitude of dv_x/dx − dv_y/dy while vibrating, before opening
    if vib:
        t_vs = float(a["vibration_start_s"])
        t0 = max(t_vs + SHEAR_SKIP_FRACTION * (t_open - t_vs), t_vs + 2 * period)
        sel = (t > t0) & (t <= t_open)
        g = ts["wall_shear_rate"].data
        out["wall_shear_rate_per_s"] = oscillation_amplitude(g[sel]) if sel.sum() > 5 else float("nan")
        out.update(_shear_rates_where_the_walls_act(run, sel))
    else:
        out.update(wall_shear_rate_per_s=0.0, wall_shear_rate_near_wall_per_s=0.0,
                   wall_shear_rate_lower_half_per_s=0.0)
    out["wall_shear_rate_estimate_per_s"] = wall_shear_rate_estimate(p["frequency_Hz"], p["amplitude_m"],
                                                                     p["box_width_m"])
    out["column_height_over_width"] = h_top / p["box_width_m"]
    if np.isfinite(out["flow_rate_kg_per_s"]) and rho_b > 0:
        out["gravity_shear_rate_per_s"] = gravity_shear_rate(out["flow_rate_kg_per_s"], rho_b, p["orifice_diameter_m"])
    else:
        out["gravity_shear_rate_per_s"] = float("nan")
    # wall-borne fraction during discharge (Figs. 5-7): mean over the regime window
    s = run_series(run)
    out_m = s["discharged_kg"]
    dis = (out_m > REGIME_WINDOW[0] * bed) & (out_m < REGIME_WINDOW[1] * bed)
    in_silo = s["mass_in_silo_kg"]
    out["wall_fraction_during_discharge"] = (float(np.mean(s["wall_mass_kg"][dis] / np.maximum(in_silo[dis], 1e-12)))
                                             if dis.any() else float("nan"))
    out["wall_fraction_before_open"] = walls_pre / bed if bed > 0 else float("nan")
    ov = np.asarray(ts["max_overlap_ratio"].data, float) if "max_overlap_ratio" in ts else np.zeros(1)
    out["max_overlap_over_radius"] = float(ov.max())
    out["fraction_samples_overlap_over_01r"] = float(np.mean(ov > 0.1))
    return _json_flat(out)


# ---------------------------------------------------------------------------------------
# every case -> the scenario's summary
# ---------------------------------------------------------------------------------------
def _num(x) -> float:
    """float(x), NaN for None (case values are None where not defined)."""
    return float("nan") if x is None else float(x)


def is_base(c) -> bool:
    """A run of the report's base set: the parameter set's default restitution, grain
    friction and box width (the seed's), with friction on the walls."""
    return (c["friction_wall"] > 0 and c["restitution_normal"] == DEFAULTS.restitution_normal
            and c["friction_grain"] == DEFAULTS.friction_grain and c["box_width_m"] == DEFAULTS.box_width_m)


def standard_grain_count(cases) -> int:
    """The level's standard column: the grain count most cases have."""
    counts = [c["n_grains"] for c in cases]
    return max(set(counts), key=counts.count)


def case_label(c, n_main: int | None = None) -> str:
    """'static' / '20 Hz / 1.5 mm', plus what differs from the defaults (and from the
    level's standard grain count ``n_main``)."""
    base = "static" if c["frequency_Hz"] == 0 else f"{c['frequency_Hz']:g} Hz / {1e3 * c['amplitude_m']:g} mm"
    if c["friction_wall"] == 0:
        base += ", frictionless walls"
    if c["restitution_normal"] != DEFAULTS.restitution_normal:
        base += f", e={c['restitution_normal']:g}"
    if c["friction_grain"] != DEFAULTS.friction_grain:
        base += f", mu={c['friction_grain']:g}"
    if n_main is not None and c["n_grains"] != n_main:
        base += f", {c['n_grains']} grains"
    return base


def _case_key(c) -> str:
    """A stable short name of a case for the report rows' ``headline`` keys."""
    k = "static" if c["frequency_Hz"] == 0 else f"{c['frequency_Hz']:g}Hz_{1e3 * c['amplitude_m']:g}mm"
    if c["friction_wall"] == 0:
        k += "_frictionless"
    return k + f"_D{1e3 * c['orifice_diameter_m']:g}"


#: columns within this fraction of the tallest count as equally tall (one Janssen set)
SAME_COLUMN_HEIGHT_REL = 0.05


def _tallest(sel):
    """Janssen fits use the tallest columns poured (the longest curve in column height
    over box width; runs recorded without it: the most grains)."""
    if not sel:
        return sel
    if all(c.get("column_height_over_width") is not None for c in sel):
        h = max(c["column_height_over_width"] for c in sel)
        return [c for c in sel if c["column_height_over_width"] >= (1 - SAME_COLUMN_HEIGHT_REL) * h]
    n = max(c["n_grains"] for c in sel)
    return [c for c in sel if c["n_grains"] == n]


@dataclass(frozen=True)
class JanssenSet:
    """The pooled pour batches of some runs and their Janssen fit (None: < 2 points)."""

    cases: list
    poured_mass_kg: np.ndarray
    apparent_mass_kg: np.ndarray
    fit: JanssenFit | None


def _pooled_janssen(sel) -> JanssenSet:
    M = np.concatenate([np.asarray(c["pour_mass_kg"], float) for c in sel]) if sel else np.zeros(0)
    Ma = np.concatenate([np.asarray(c["pour_apparent_mass_kg"], float) for c in sel]) if sel else np.zeros(0)
    ok = np.isfinite(Ma)
    fit = fit_janssen(M[ok], Ma[ok]) if ok.sum() >= 2 else None
    return JanssenSet(sel, M, Ma, fit)


def janssen_sets(cases) -> tuple:
    """(still fill, vibrating fill): the tallest base columns poured with still walls
    (or static runs) and with vibrating walls, pooled, with their Janssen fits."""
    base = [c for c in cases if is_base(c)]
    static_fill = _tallest([c for c in base if not c["vibrate_during_fill"] or c["frequency_Hz"] == 0])
    vib_fill = _tallest([c for c in base if c["vibrate_during_fill"] and c["frequency_Hz"] > 0])
    return _pooled_janssen(static_fill), _pooled_janssen(vib_fill)


@dataclass(frozen=True)
class BeverlooCondition:
    """The Beverloo fit of the base runs at one vibration (f [Hz], A [m]) of the level's
    standard column: fit, mean bulk density [kg/m^3], grain diameter [m], cases."""

    frequency_Hz: float
    amplitude_m: float
    fit: BeverlooFit
    bulk_density_kg_m3: float
    grain_diameter_m: float
    cases: list
    fixed_k: BeverlooFixedK | None = None

    @property
    def orifices_m(self) -> list:
        return sorted({c["orifice_diameter_m"] for c in self.cases})


def beverloo_fits(cases) -> dict:
    """{(f, A): BeverlooCondition} for each vibration with >= 3 orifices among the base,
    unblocked runs of the standard grain count that have a flow rate."""
    base = [c for c in cases if is_base(c)]
    if not cases:
        return {}
    n_main = standard_grain_count(cases)
    out = {}
    for key in sorted({(c["frequency_Hz"], c["amplitude_m"]) for c in base}):
        sel = [c for c in base if (c["frequency_Hz"], c["amplitude_m"]) == key and c["n_grains"] == n_main
               and c["flow_rate_kg_per_s"] is not None and not c["blocked"]]
        if len({c["orifice_diameter_m"] for c in sel}) >= 3:
            rho = float(np.nanmean([_num(c["bulk_density_kg_m3"]) for c in sel]))
            d_grain = sel[0]["grain_diameter_m"]
            D, W = [c["orifice_diameter_m"] for c in sel], [c["flow_rate_kg_per_s"] for c in sel]
            try:
                fit = fit_beverloo(D, W, rho, d_grain)
            except (ValueError, RuntimeError):
                continue
            try:
                fixed = fit_beverloo_fixed_k(D, W, rho, d_grain)
            except ValueError:
                fixed = None
            out[key] = BeverlooCondition(key[0], key[1], fit, rho, d_grain, sel, fixed)
    return out


#: the keys of each case kept in summary.json
CASE_KEYS = ("frequency_Hz", "amplitude_m", "orifice_diameter_m", "flow_rate_kg_per_s", "regime",
             "wall_shear_rate_per_s", "wall_shear_rate_estimate_per_s", "gravity_shear_rate_per_s",
             "regime_exponent", "regime_exponent_se", "apparent_over_bed_before_open",
             "wall_fraction_before_open", "wall_fraction_during_discharge", "friction_wall",
             "restitution_normal", "friction_grain", "vibrate_during_fill", "bed_mass_kg",
             "bulk_density_kg_m3", "blocked", "label", "state_id", "max_overlap_over_radius",
             "fraction_samples_overlap_over_01r", "cpu_time_s", "wall_shear_rate_near_wall_per_s",
             "wall_shear_rate_lower_half_per_s", "column_height_over_width", "grain_diameter_m", "n_grains")

NOTES = ("M_s is the fitted Janssen saturation mass; None means hydrostatic (1/M_s compatible with 0) "
         "or not enough data. The Janssen 'vibrating' fit uses runs poured with vibrating walls "
         "(vibrate_during_fill). Regime from the exponent n of W ~ M_in^n over "
         f"{REGIME_WINDOW[0]:.0%}-{REGIME_WINDOW[1]:.0%} of the bed discharged.")


def summary_cases(cases) -> list:
    """The cases as summary.json lists them: labelled, sorted by (f, A, wall friction, D)."""
    if not cases:
        return []
    n_main = standard_grain_count(cases)
    out = []
    for c in sorted(cases, key=lambda c: (c["frequency_Hz"], c["amplitude_m"], c["friction_wall"],
                                          c["orifice_diameter_m"])):
        d = {k: c.get(k) for k in CASE_KEYS}
        d["label"] = case_label(c, n_main)
        out.append(d)
    return out


def _report(cases, static: JanssenSet, vib: JanssenSet, bev) -> list:
    """The report rows of the level's runs (the box-size study adds its own)."""
    rows = []
    j = static.fit
    if j is not None:
        r = j.ratio_at_max
        saturates = math.isfinite(j.saturation_mass_kg)
        ours = (f"M_app/M = {r:.3f} at M = {1e3 * max(static.poured_mass_kg):.1f} g; "
                f"M_s = {1e3 * j.saturation_mass_kg:.1f} ± {1e3 * j.saturation_mass_se_kg:.1f} g"
                if saturates else f"M_app/M = {r:.3f}, no significant saturation")
        rows.append(row(f"static walls ({static.cases[0]['n_grains']} grains, {len(static.cases)} run(s)): "
                        "Janssen screening (1/M_s > 2 se, i.e. M_app bends below M)",
                        PAPER["janssen_static"], ours, holds=saturates and r < 1, headline="janssen_static"))
        rho = float(np.nanmean([_num(c["bulk_density_kg_m3"]) for c in static.cases]))
        if saturates and rho > 0:
            W_box = DEFAULTS.box_width_m
            lam = j.saturation_mass_kg / (rho * W_box ** 2)
            rows.append(row("static walls: Janssen length lambda/W = M_s/(rho_B W^3)", None, round(lam / W_box, 2),
                            headline="janssen_length_over_width",
                            note="the seed shows M_app(M) only as a figure, with the simulation scaled x5"))
    if vib.fit is not None:
        rows.append(row("vibrating fill (20 Hz / 1.5 mm): M_app/M of the full column", PAPER["hydrostatic_fill"],
                        vib.fit.ratio_at_max, headline="hydrostatic_fill"))
    for c in cases:
        if c["frequency_Hz"] > 0 and not c["vibrate_during_fill"] and c["friction_wall"] > 0:
            r = c["apparent_over_bed_before_open"]
            if r is not None:
                rows.append(row(f"{c['label']}, D={1e3 * c['orifice_diameter_m']:g} mm: bottom mass / bed before "
                                "opening", PAPER["bottom_before_open"], r,
                                headline=f"bottom_before_open_{_case_key(c)}"))
    for key, cond in sorted(bev.items()):
        f = cond.fit
        tag = "static walls" if key == (0.0, 0.0) else f"{key[0]:g} Hz / {1e3 * key[1]:g} mm"
        suffix = "" if key == (0.0, 0.0) else f"_{key[0]:g}Hz"
        D = cond.orifices_m
        where = (f"{len(D)} orifices D = {', '.join(f'{1e3 * x:g}' for x in D)} mm, D/W = "
                 f"{min(D) / DEFAULTS.box_width_m:.2f}-{max(D) / DEFAULTS.box_width_m:.2f}, D/d = "
                 f"{min(D) / cond.grain_diameter_m:.1f}-{max(D) / cond.grain_diameter_m:.1f}")
        rows.append(row(f"Beverloo C, k free ({tag})", PAPER["beverloo_C"], f.C, headline=f"beverloo_C{suffix}",
                        ours_text=f"{f.C:.3f} ± {f.C_se:.3f}", note=where))
        rows.append(row(f"Beverloo k, C free ({tag})", PAPER["beverloo_k"], f.k, headline=f"beverloo_k{suffix}",
                        ours_text=f"{f.k:.3f} ± {f.k_se:.3f}", note=where))
        if cond.fixed_k is not None:
            fk = cond.fixed_k
            rows.append(row(f"Beverloo C with k fixed at {fk.k:g} ({tag})", PAPER["beverloo_C"], fk.C,
                            headline=f"beverloo_C_fixed_k{suffix}", ours_text=f"{fk.C:.3f} ± {fk.C_se:.3f}",
                            note=f"{where}; rms relative residual {fk.rms_relative_residual:.3f}"))
    for c in cases:
        key = (c["frequency_Hz"], c["amplitude_m"])
        if key in REGIME_CLAIMS and c["regime"] != "undetermined":
            claim = PAPER[REGIME_CLAIMS[key]] if c["friction_wall"] > 0 else PAPER["regime_frictionless"]
            expected = PAPER[REGIME_CLAIMS[key]].text
            quantity = (f"{c['label']}, D={1e3 * c['orifice_diameter_m']:g} mm: discharge regime "
                        f"(n in W ~ M_in^n = {c['regime_exponent']:.2f} ± {c['regime_exponent_se']:.2f})"
                        if c["regime_exponent"] is not None else f"{c['label']}: discharge regime")
            rows.append(row(quantity, claim, c["regime"], ours_text=c["regime"], holds=c["regime"] == expected,
                            headline=f"regime_{_case_key(c)}"))
    for key, name in SHEAR_VALUES.items():
        sel = [c for c in cases if (c["frequency_Hz"], c["amplitude_m"]) == key and c["friction_wall"] > 0]
        if not sel:
            continue
        est = sel[0]["wall_shear_rate_estimate_per_s"]
        tag = f"{key[0]:g} Hz / {1e3 * key[1]:g} mm"
        rows.append(row(f"wall-induced shear rate at {tag}, the seed's estimate 4 v_wall/W [1/s]", PAPER[name], est,
                        headline=name,
                        note="like for like: the seed's number is this estimate (v_wall = 2 pi f A, W the box "
                             "width); it checks our reading of the vibration amplitude"))
        for k, where in (("wall_shear_rate_near_wall_per_s", "in the bands next to the walls"),
                         ("wall_shear_rate_lower_half_per_s", "in the lower half of the column"),
                         ("wall_shear_rate_per_s", "over the whole column")):
            vals = [c[k] for c in sel if c.get(k) is not None]
            if vals and est:
                v = float(np.mean(vals))
                rows.append(row(f"measured shear rate {where} / the estimate 4 v_wall/W, {tag} [1]", None,
                                v / est, headline=f"{name}_measured_over_estimate_{k.split('_per_s')[0][16:] or 'all'}",
                                ours_text=f"{v / est:.2f} ({v:.1f} of {est:.1f} 1/s)",
                                note="measured: amplitude (sqrt 2 x rms) of dv_x/dx - dv_y/dy while the walls "
                                     "vibrate, before opening (docs/vibrating_silo.md, 'Wall shear rate'); "
                                     "below 1 where the column does not follow the walls (the seed's Fig. 8b "
                                     "shows it detach at 50 Hz)"))
    for key, (name, want) in WALL_CLAIMS.items():
        sel = [c for c in cases if (c["frequency_Hz"], c["amplitude_m"]) == key and c["friction_wall"] > 0
               and c["wall_fraction_during_discharge"] is not None and c["wall_fraction_before_open"] is not None]
        for c in sel[:1]:
            before, during = c["wall_fraction_before_open"], c["wall_fraction_during_discharge"]
            recovered = during - before > WALL_RECOVERY_THRESHOLD
            rows.append(row(f"{c['label']}, D={1e3 * c['orifice_diameter_m']:g} mm: wall-borne fraction of the "
                            "mass inside, before opening -> during discharge",
                            PAPER[name] if name else None, during - before,
                            ours_text=f"{before:.3f} -> {during:.3f}",
                            holds=None if want is None else recovered == want,
                            headline=f"walls_after_opening_{_case_key(c)}",
                            note=f"rise {during - before:+.3f}" + ("" if name else
                                                                    "; static walls carry weight throughout "
                                                                    "(Janssen), the seed gives no number")))
    return rows


#: headlines a level cannot resolve, with the reason (its rows say "not resolved at this
#: level"; the reference level's numbers stand beside them in the report)
UNRESOLVED = {
    "quick": {
        "beverloo_C": "3 orifices (one degree of freedom for C and k together) of D/d = 4.8-7.0 in a box "
                      "only 10.8 coarse grains wide; the reference level fits 5 orifices of finer grains",
        "beverloo_k": "3 orifices (one degree of freedom for C and k together); see the reference level",
        "beverloo_C_fixed_k": "3 large orifices of coarse grains (D/W 0.45-0.65); see the reference level",
    },
}


def resolve_at_level(rows, cases) -> list:
    """Mark the rows of headlines the cases' level cannot resolve (:data:`UNRESOLVED`)."""
    levels = {c.get("level") for c in cases}
    if len(levels) != 1:
        return rows
    why = UNRESOLVED.get(levels.pop(), {})
    out = []
    for r in rows:
        if r.get("headline") in why and r["verdict"] != "no paper value":
            r = dict(r, verdict_if_resolved=r["verdict"], verdict="not resolved at this level",
                     not_resolved_why=why[r["headline"]])
        out.append(r)
    return out


def summarize(cases) -> Summary:
    """Every case of a results folder -> summary.json's numbers (Janssen fits of the still
    and the vibrating fill, Beverloo fits, the labelled cases, notes) and the report rows."""
    if not cases:
        raise ValueError("summarize: no vibrating_silo case")
    static, vib = janssen_sets(cases)
    bev = beverloo_fits(cases)
    bev_static = bev.get((0.0, 0.0))
    listed = summary_cases(cases)
    js, jv = static.fit, vib.fit
    numbers = dict(
        janssen_Ms_static_kg=_finite_or_none(js.saturation_mass_kg) if js else None,
        janssen_Ms_static_se_kg=_finite_or_none(js.saturation_mass_se_kg) if js else None,
        janssen_Ms_vibrating_kg=_finite_or_none(jv.saturation_mass_kg) if jv else None,
        janssen_Ms_vibrating_se_kg=_finite_or_none(jv.saturation_mass_se_kg) if jv else None,
        janssen_vibrating_hydrostatic=jv.hydrostatic if jv else None,
        janssen_ratio_static=js.ratio_at_max if js else None,
        janssen_ratio_vibrating=jv.ratio_at_max if jv else None,
        beverloo_C=_finite_or_none(bev_static.fit.C) if bev_static else None,
        beverloo_C_se=_finite_or_none(bev_static.fit.C_se) if bev_static else None,
        beverloo_k=_finite_or_none(bev_static.fit.k) if bev_static else None,
        beverloo_k_se=_finite_or_none(bev_static.fit.k_se) if bev_static else None,
        beverloo_fits={f"{k[0]:g}Hz_{1e3 * k[1]:g}mm": dict(C=_finite_or_none(v.fit.C),
                                                            C_se=_finite_or_none(v.fit.C_se),
                                                            k=_finite_or_none(v.fit.k), k_se=_finite_or_none(v.fit.k_se),
                                                            bulk_density_kg_m3=v.bulk_density_kg_m3,
                                                            n_orifices=v.fit.n_points)
                       for k, v in bev.items()},
        beverloo_fixed_k=(dict(k=bev_static.fixed_k.k, C=bev_static.fixed_k.C, C_se=bev_static.fixed_k.C_se)
                          if bev_static is not None and bev_static.fixed_k is not None else None),
        beverloo_fixed_k_fits={f"{k[0]:g}Hz_{1e3 * k[1]:g}mm": dict(k=v.fixed_k.k, C=v.fixed_k.C, C_se=v.fixed_k.C_se)
                               for k, v in bev.items() if v.fixed_k is not None},
        beverloo_orifices_m=bev_static.orifices_m if bev_static is not None else [],
        janssen_column_height_over_width=(float(np.mean([c["column_height_over_width"] for c in static.cases]))
                                          if static.cases and all(c.get("column_height_over_width") is not None
                                                                  for c in static.cases) else None),
        cases=listed,
        notes=NOTES,
    )
    return Summary(numbers=numbers, report=resolve_at_level(_report(listed, static, vib, bev), cases))


# ---------------------------------------------------------------------------------------
# the box-size study (yade_scripts/tables/vibrating_silo.box_size.table; seed Figs. 9-10)
# ---------------------------------------------------------------------------------------
def scaled_flow_rate(flow_rate_kg_per_s, static_rate_kg_per_s: float, wall_shear_rate_per_s: float):
    """Seed 003 Fig. 10: (W − W_static) / γ̇_wall [kg] — the flow rate beyond the
    static-wall rate per unit wall-induced shear rate [1/s]."""
    if not (wall_shear_rate_per_s > 0):
        raise ValueError(f"wall_shear_rate_per_s: must be > 0, got {wall_shear_rate_per_s!r}")
    return (np.asarray(flow_rate_kg_per_s, float) - static_rate_kg_per_s) / wall_shear_rate_per_s


#: box-size study: every run's rate is the mean over this window after the opening [s]
#: (the same for both boxes; the 2 s quick discharge empties only 25 % of the large box,
#: short of REGIME_WINDOW's 60 %)
STUDY_RATE_WINDOW_S = (0.2, 1.8)


def early_flow_rate(t, discharged, t_open: float, window=STUDY_RATE_WINDOW_S) -> float:
    """Mean flow rate [kg/s]: slope of the discharged mass [kg] against time [s] over
    ``window`` [s after the opening]; NaN when fewer than 3 samples fall in it."""
    t = np.asarray(t, float)
    m = np.asarray(discharged, float)
    sel = (t >= t_open + window[0]) & (t <= t_open + window[1])
    if sel.sum() < 3:
        return float("nan")
    return float(np.polyfit(t[sel], m[sel], 1)[0])


def _twin_key(c, with_box=True):
    """Every parameter of a study run but the vibration (and, optionally, the box)."""
    k = (c["orifice_diameter_m"], c["friction_wall"], c["friction_grain"], c["restitution_normal"],
         c["vibrate_during_fill"] and c["frequency_Hz"] > 0, c["grains_per_mm2"])
    return k + ((c["box_width_m"], c["n_grains"]) if with_box else ())


def study_case(run) -> dict:
    """:func:`analyze_run` of a box-size study run plus its early flow rate
    (:data:`STUDY_RATE_WINDOW_S`), the fraction of its bed discharged and its grains per
    mm^2 of the box (the column height at one grain size)."""
    c = analyze_run(run)
    out_m = run.time_series["discharged_mass"].data
    c.update(early_rate_kg_per_s=_finite_or_none(early_flow_rate(run.time, out_m,
                                                                 float(run.attrs["outlet_open_time_s"]))),
             discharged_fraction=float(out_m[-1] / run.attrs["bed_mass_kg"]),
             grains_per_mm2=round(c["n_grains"] / c["box_width_m"] ** 2 * 1e-6, 3))
    return c


def _static_rate(c, static_runs):
    """The static-wall early rate of the run's twin (every parameter the same but the
    vibration; a folder may also hold e.g. the quick table's shorter or frictionless
    static runs); without one, the static run of the other box with the same fill
    (Beverloo: the rate depends on the orifice, not on the box width).  Returns
    (rate [kg/s] or None, "same box" / "other box" / None)."""
    same = [s["early_rate_kg_per_s"] for s in static_runs if _twin_key(s) == _twin_key(c)]
    other = [s["early_rate_kg_per_s"] for s in static_runs
             if _twin_key(s, False) == _twin_key(c, False) and s["box_width_m"] != c["box_width_m"]]
    if len(same) > 1 or (not same and len(other) > 1):
        raise ValueError(f"box_size study: {len(same) or len(other)} static runs match run {c['state_id']}; "
                         "keep one per box in the study folder")
    if same:
        return same[0], "same box"
    return (other[0], "other box") if other else (None, None)


def _ratio(a, b):
    return a / b if a and b else None


def build_box_size(runs) -> dict:
    """Seed 003 Figs. 9-10: flow rate in two box sizes at the same vibration, from the run
    records of the table vibrating_silo.box_size.table (pure: records in, dict out).

    ``runs``: per run its box width [m], grains, f, A, the early flow rate over
    :data:`STUDY_RATE_WINDOW_S` [kg/s] (and the level's rate over the mass window when
    reached), regime (exponent n ± se), measured wall shear rate [1/s] (and 4 v_wall/W),
    the static-wall rate of the same box and orifice (``static_rate_from`` says where
    from) and the scaled rate (W − W_static)/γ̇_wall of Fig. 10 with both shear rates.
    ``comparison``: large box / small box at the same vibration (flow rate, wall shear
    rate, scaled rates); None without such a pair.
    """
    cases = [study_case(r) for r in runs]
    if not cases:
        raise ValueError("box_size study: no run")
    static_runs = [c for c in cases if c["frequency_Hz"] == 0 and c["early_rate_kg_per_s"] is not None]
    rows = []
    for c in sorted(cases, key=lambda c: (c["box_width_m"], c["frequency_Hz"], c["amplitude_m"])):
        w_static, static_from = _static_rate(c, static_runs)
        w = c["early_rate_kg_per_s"]
        ok = w_static is not None and w is not None and c["frequency_Hz"] > 0
        g, g_est = c["wall_shear_rate_per_s"], c["wall_shear_rate_estimate_per_s"]
        scaled = float(scaled_flow_rate(w, w_static, g)) if ok and g and g > 0 else None
        scaled_est = float(scaled_flow_rate(w, w_static, g_est)) if ok and g_est > 0 else None
        rows.append(dict(box_width_m=c["box_width_m"], n_grains=c["n_grains"], frequency_Hz=c["frequency_Hz"],
                         amplitude_m=c["amplitude_m"], orifice_diameter_m=c["orifice_diameter_m"],
                         flow_rate_kg_per_s=c["flow_rate_kg_per_s"], regime=c["regime"],
                         regime_exponent=c["regime_exponent"], regime_exponent_se=c["regime_exponent_se"],
                         wall_shear_rate_per_s=g, wall_shear_rate_estimate_per_s=g_est,
                         early_rate_kg_per_s=w, discharged_fraction=c["discharged_fraction"],
                         static_rate_kg_per_s=w_static, static_rate_from=static_from, scaled_flow_rate_kg=scaled,
                         scaled_flow_rate_estimate_kg=scaled_est,
                         bed_mass_kg=c["bed_mass_kg"], state_id=c["state_id"], cpu_time_s=c["cpu_time_s"]))
    vib = [r for r in rows if r["frequency_Hz"] > 0]
    widths = sorted({r["box_width_m"] for r in vib})
    comparison = None
    if len(widths) == 2:
        small, large = ([r for r in vib if r["box_width_m"] == w] for w in widths)
        pairs = [(a, b) for a in small for b in large
                 if (a["frequency_Hz"], a["amplitude_m"], a["orifice_diameter_m"])
                 == (b["frequency_Hz"], b["amplitude_m"], b["orifice_diameter_m"])
                 and a["early_rate_kg_per_s"] and b["early_rate_kg_per_s"]]
        if pairs:
            a, b = pairs[0]
            comparison = dict(small_box_m=widths[0], large_box_m=widths[1], rate_window_s=list(STUDY_RATE_WINDOW_S),
                              large_over_small_flow_rate=b["early_rate_kg_per_s"] / a["early_rate_kg_per_s"],
                              large_over_small_wall_shear_rate=_ratio(b["wall_shear_rate_per_s"],
                                                                      a["wall_shear_rate_per_s"]),
                              # Fig. 10: (W - W_static) / shear rate, large / small (1 = collapse)
                              scaled_rate_ratio_measured_shear=_ratio(b["scaled_flow_rate_kg"],
                                                                      a["scaled_flow_rate_kg"]),
                              scaled_rate_ratio_estimated_shear=_ratio(b["scaled_flow_rate_estimate_kg"],
                                                                       a["scaled_flow_rate_estimate_kg"]))
    return dict(runs=rows, comparison=comparison, cpu_time_s=float(sum(r["cpu_time_s"] for r in rows)))


def box_size_rows(study: dict) -> list:
    """Report rows of the box-size study: the larger box flows slower than the standard
    one at the same vibration (Fig. 9), and the scaled rates (W − W_static)/γ̇_wall of the
    two boxes collapse (Fig. 10) — with γ̇_wall = 4 v_wall/W (the seed's estimate; verdict)
    and with our measured shear-rate amplitude (shown)."""
    c = study.get("comparison")
    src = study.get("source", "")
    if not c:
        return [row("box-size study: flow rate in the 1.5x larger box", PAPER["box_size_slower"],
                    "no pair of boxes at the same vibration", holds=False, headline="box_size_flow_rate_ratio",
                    note=src)]
    r = c["large_over_small_flow_rate"]
    rows = [row(f"box-size study: flow rate, {1e3 * c['large_box_m']:.0f} mm box / {1e3 * c['small_box_m']:.0f} mm "
                f"box, same vibration (rate over {c['rate_window_s'][0]:g}-{c['rate_window_s'][1]:g} s after opening)",
                PAPER["box_size_slower"], r, ours_text=f"{r:.3f}", holds=r < 1,
                headline="box_size_flow_rate_ratio", note=src)]
    est, meas = c.get("scaled_rate_ratio_estimated_shear"), c.get("scaled_rate_ratio_measured_shear")
    if est is not None:
        rows.append(row("box-size study: scaled rate (W - W_static)/shear rate, large box / small box "
                        "(shear rate 4 v_wall/W)", PAPER["box_size_collapse"], est,
                        headline="box_size_scaled_rate_ratio",
                        note=(f"{meas:.3f} with our measured shear rates" if meas is not None
                              else "measured shear rates: n/a") + f"; {src}"))
    return rows


STUDIES = {
    "box_size": Study(
        title="vibrating_silo box-size study (seed 003 Figs. 9-10): a 1.5x larger box at 50 Hz / 2 mm",
        required_keys=("runs", "comparison"),
        report_rows=box_size_rows,
        build=build_box_size),
}
