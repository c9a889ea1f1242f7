"""soybean_silo analysis (seed 001: conical soybean silo, with and without a central
decompression tube): discharge time, wall pressure per height band, overpressure
coefficient γ, mass flow index (MFI), outlet state — pure functions — and the scenario
interface (:mod:`analysis.scenario`): :data:`PAPER`, :data:`HEADLINES`,
:func:`analyze_run` (one run -> one flat dict), :func:`summarize` (the cases -> the
summary numbers and report rows) and :func:`curves` (one run -> the series the figures
draw).

What seed 001 (``001_6967025af02fcafe.txt``) states and how ours is compared with it is
in :data:`PAPER`, each entry with its place in the seed and its tolerance.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from analysis import discharge
from analysis import paper as P
from analysis.scenario import Headline, Study, Summary
from analysis.timeseries import moving_average
from silolib.params import LEVELS
from silolib.params.soybean_silo import (PAPER_TUBE_BORE_OVER_GRAIN, PAPER_TUBE_HOLE_OVER_GRAIN,
                                         SoybeanSiloParams)

MFI_THRESHOLD = 0.3          # mass flow above, funnel flow below (seed 001, Sec. 4.1, after eq. 8)
DISCHARGE_FRACTION = 0.95    # "discharge time" = time at which this fraction of the bed has left
CLOG_PAUSE_FRACTION = 0.25   # outflow paused longer than this fraction of the recorded discharge: clogged
INTERMITTENT_PAUSE_FRACTION = 0.1   # ... longer than this: intermittent (arches forming and breaking)
MFI_STARTUP_S = 0.2          # the mean MFI leaves out the first 0.2 s after the opening (start-up)
CLUMP_MEMBERS = 4            # spheres per clump (seed 001, Sec. 3.2, Fig. 2)
BEVERLOO_K = 1.5             # Beverloo's empty-annulus constant used to rescale coarse clumps' discharge
_DEFAULTS = SoybeanSiloParams()   # the parameter set's defaults (s = 1 is the seed's grain size)

# ---------------------------------------------------------------------------------------------
# the paper's values and claims, and the tolerances under the policy of analysis.paper
# ---------------------------------------------------------------------------------------------
#: measured noise that sets our tolerances (docs/soybean_silo.md, speed against error):
#: largest γ change of a run that changes no physics (the Verlet-distance row of the sweep,
#: docs/speed_error/soybean_silo.json: -4.1 %; two seeds at s = 2.7 differ by 2.2 %)
GAMMA_RUN_NOISE = 0.041
#: T95 difference of two seeds of the same physics at s = 2.7, no tube (sweep rows whole_s2.7
#: and whole_s2.7_seed2 of docs/speed_error/soybean_silo.json: 19.85 and 18.29 s, -7.8 %)
DISCHARGE_TIME_SEED_SPREAD = 0.078
#: every settled bed we measured was flat: -7 to +3 deg (pour and lattice, docs/soybean_silo.md)
HEAP_MIN_DEG = 10.0
STATIC_MAX_SMOOTH_RINGS = 3          # running mean of the ring field when looking for its static maximum
STATIC_MAX_NEAR_TRANSITION_M = 0.02  # "at the top of the cone": within 20 mm (half the seed's band H2) of 85 mm
TUBE_CONTENTS_LEFT_MIN = 0.5         # the tube's contents flow out: at least half of them left the tube


def _regime_criterion(side: str) -> str:
    """The test of a flow-regime claim: the mean MFI after the start-up lies ``side``
    ("above": mass flow, "below": funnel flow) the seed's threshold."""
    return f"mean MFI over t > {MFI_STARTUP_S:g} s after the opening {side} {MFI_THRESHOLD:g} (the seed's threshold)"


PAPER = {
    "discharge_time_no_tube_s": P.PaperValue(
        8.0, "s", "seed 001, Sec. 3.3: last frame of the discharge, Figs. 3-4 (t = 0, 2, 4, 6, 8 s); "
        "outflow mass, Fig. 7 (not tabulated)",
        tolerance=2.0, reason="the seed states no discharge time: it is read from the frame times of "
        "Figs. 3-4, 2 s apart, so it is known to one frame interval"),
    "discharge_time_tube_s": P.PaperValue(
        11.0, "s", "seed 001, Sec. 3.3: last frame of the discharge, Figs. 5-6 (t = 0, 2, 3.5, 5, 7, 11 s); "
        "outflow mass, Fig. 8 (not tabulated)",
        tolerance=4.0, reason="the seed states no discharge time: it is read from the frame times of "
        "Figs. 5-6, whose last two frames are 4 s apart",
        wide_reason="the seed's frames jump from 7 s to 11 s, so its emptying time is not known better "
        "than that interval (±36 %)"),
    "gamma_no_tube": P.PaperValue(
        1.18, "1", "seed 001, Sec. 4.2, eq. 9, Fig. 18 ('about 1.18')",
        tolerance_rel=2 * GAMMA_RUN_NOISE, reason="the seed gives no uncertainty; 2x the largest γ change "
        "of a run that changes no physics (4.1 %, Verlet-distance row, docs/speed_error/soybean_silo.json)"),
    "gamma_tube": P.PaperValue(
        1.32, "1", "seed 001, Sec. 4.2, eq. 9, Fig. 19 ('about 1.32')",
        tolerance_rel=2 * GAMMA_RUN_NOISE, reason="the seed gives no uncertainty; 2x the largest γ change "
        "of a run that changes no physics (4.1 %, Verlet-distance row, docs/speed_error/soybean_silo.json)"),
    "max_static_band_height_m": P.PaperValue(
        0.08, "m", "seed 001, Sec. 4.2, Figs. 18-20: the largest static pressure in band H2, "
        "H_z = 80 mm (the top of the cone), with and without the tube",
        tolerance=0.02, reason="the seed names a band by its centre; half the width of band H2 "
        "(60-100 mm, pressure_band_edges_mm after Fig. 17): only that band's centre lies within"),
    "regime_no_tube": P.PaperClaim(
        "mass flow without the tube (MFI > 0.3 from 2 to 5 s)", "seed 001, Sec. 4.1, eq. 8, Fig. 14",
        criterion=_regime_criterion("above")),
    "regime_tube": P.PaperClaim(
        "funnel flow with the tube (MFI < 0.3 throughout)", "seed 001, Sec. 4.1, eq. 8, Fig. 16",
        criterion=_regime_criterion("below")),
    "outlet_flows": P.PaperClaim(
        "the outlet flows until the silo is empty", "seed 001, Sec. 3.3, Figs. 7-8 (outflow mass)",
        criterion=f"no pause in the outflow longer than {100 * INTERMITTENT_PAUSE_FRACTION:g} % of the "
        "recorded discharge, counted from the first exit (outlet_state 'flowing')"),
    "heap_of_repose": P.PaperClaim(
        "the filled bed forms a heap at its angle of repose (angle not given)", "seed 001, Sec. 3.3, Fig. 5",
        criterion=f"settled heap angle >= {HEAP_MIN_DEG:g} deg (above the -7 to +3 deg of every flat bed "
        "we measured, docs/soybean_silo.md)"),
    "static_max_at_cone_top": P.PaperClaim(
        "the maximum static wall pressure is at the top of the conical hopper", "seed 001, Abstract; Sec. 4.2, "
        "Figs. 18-20 (band H2, H_z = 80 mm, just below the transition at 85 mm)",
        criterion=f"the static maximum of the ring field (a {STATIC_MAX_SMOOTH_RINGS}-ring running mean) lies within "
                  f"{1e3 * STATIC_MAX_NEAR_TRANSITION_M:g} mm of the cone/cylinder transition"),
    "funnel_onset_bed_height_m": P.PaperValue(
        0.39, "m", "seed 001, Sec. 4.1, Fig. 9: 'When the height of grains is lower than 390 mm, the flow pattern "
        "transition occurs' (no tube)",
        tolerance=0.05, reason="the seed gives no uncertainty and reads the height from Fig. 9, whose frames are 2 s "
        "apart (t = 1, 3 s); its bed falls about 0.1 m in 2 s (13.7 kg in about 8 s, 33 kg per metre of cylinder): "
        "half of that"),
    "tube_contents_flow": P.PaperClaim(
        "with the tube, the grains in the tube flow out first when the valve opens",
        "seed 001, Sec. 3.3 (Figs. 5-6) and Sec. 4.1 (Fig. 11)",
        criterion=f"at least {100 * TUBE_CONTENTS_LEFT_MIN:g} % of the clumps inside the tube at the opening have "
                  "left it by the end of the recorded discharge (tube_contents_left_fraction)"),
    "tube_slows_discharge": P.PaperClaim(
        "the discharge is slower with the tube (8 s against 11 s)",
        "seed 001, Sec. 4.2 (text on Fig. 24: lower flow rate with the tube); Figs. 3-6",
        criterion=f"T95(tube) / T95(no tube) > {1 + 2 * DISCHARGE_TIME_SEED_SPREAD:.3g}: 1 + 2x the T95 "
        "difference of two seeds of the same physics (7.8 %, s = 2.7, docs/speed_error/soybean_silo.json)"),
}

#: the per-run headline numbers (the speed-against-error sweep compares them)
HEADLINES = (
    Headline("discharge_time_s", "discharge time (extrapolated)", "s"),
    Headline("flow_rate_kg_per_s", "mass flow rate", "kg/s"),
    Headline("overpressure_coefficient", "overpressure coefficient gamma", "1"),
    Headline("mfi_mean", "mass flow index", "1"),
    Headline("max_static_wall_pressure_Pa", "largest static wall pressure", "Pa"),
)


# ---------------------------------------------------------------------------------------------
# the static state at rest (the scene's settle and the analysis use the same rule)
# ---------------------------------------------------------------------------------------------
class RestWindow:
    """The bed is at rest when the mean kinetic energy per grain is below ``ke_per_grain_J``
    [J] and the fastest grain is slower than ``max_speed_m_s`` [m/s], both without a break
    for ``hold_s`` [s].

    Feed it the samples in time order with :meth:`update` (t [s], kinetic energy per grain
    [J], largest grain speed [m/s]); it returns True from the first sample at which the
    criteria have held for ``hold_s``.  ``onset_s`` is then the time the unbroken window
    began (None before), ``reached_s`` the time it completed.  Pure Python: the scene
    drives it every tick, :func:`rest_onset` runs it over a recorded series."""

    def __init__(self, ke_per_grain_J: float, max_speed_m_s: float, hold_s: float):
        for name, v in (("rest_ke_per_grain_J", ke_per_grain_J), ("rest_max_speed_m_s", max_speed_m_s),
                        ("rest_hold_s", hold_s)):
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0 (a criterion that can hold), got {v!r}")
        self.ke_per_grain_J = float(ke_per_grain_J)
        self.max_speed_m_s = float(max_speed_m_s)
        self.hold_s = float(hold_s)
        self.onset_s = None
        self.reached_s = None
        self.last = None

    def holds(self, ke_per_grain: float, max_speed: float) -> bool:
        return ke_per_grain < self.ke_per_grain_J and max_speed < self.max_speed_m_s

    def update(self, t: float, ke_per_grain: float, max_speed: float) -> bool:
        self.last = (float(t), float(ke_per_grain), float(max_speed))
        if self.reached_s is not None:
            return True
        if not self.holds(ke_per_grain, max_speed):
            self.onset_s = None
            return False
        if self.onset_s is None:
            self.onset_s = float(t)
        if t - self.onset_s >= self.hold_s - 1e-12:
            self.reached_s = float(t)
            return True
        return False


def rest_onset(t, ke_per_grain, max_speed, ke_per_grain_J: float, max_speed_m_s: float, hold_s: float,
               t_from: float | None = None):
    """(onset, reached) [s] of the first window of ``hold_s`` in which the recorded mean
    kinetic energy per grain [J] and largest grain speed [m/s] stay below their bounds
    (:class:`RestWindow`), looking from ``t_from`` [s] on; (None, None) when the record
    holds none."""
    t = np.asarray(t, float)
    ke = np.asarray(ke_per_grain, float)
    vm = np.asarray(max_speed, float)
    if not (len(t) == len(ke) == len(vm)):
        raise ValueError("ke_per_grain, max_speed: must have the length of t")
    w = RestWindow(ke_per_grain_J, max_speed_m_s, hold_s)
    for ti, k, v in zip(t, ke, vm):
        if t_from is not None and ti < t_from:
            continue
        if w.update(ti, k, v):
            return w.onset_s, w.reached_s
    return None, None


# ---------------------------------------------------------------------------------------------
# wall pressure and overpressure
# ---------------------------------------------------------------------------------------------
def _finite_2d(name, a):
    a = np.asarray(a, float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name}: expected (n_times, n_bands), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def static_pressure(t, pressure, t_start: float, t_end: float) -> np.ndarray:
    """P_ns per band [Pa]: mean of ``pressure`` (n_times, n_bands) [Pa] over the
    static window [t_start, t_end] [s]."""
    t = np.asarray(t, float)
    P = _finite_2d("pressure", pressure)
    sel = (t >= t_start) & (t <= t_end)
    if sel.sum() < 1:
        raise ValueError(f"t_start, t_end: no sample in the static window [{t_start}, {t_end}] s")
    return P[sel].mean(axis=0)


def dynamic_max_pressure(t, pressure, t_open: float, t_end: float | None = None,
                         smooth_s: float = 0.05) -> np.ndarray:
    """P_nd per band [Pa]: the largest value during discharge (t ≥ ``t_open`` [s]) of the
    band pressure smoothed by a ``smooth_s`` [s] running mean (DEM band forces are
    spiky; the seed's curves are sampled every ~0.05 s)."""
    t = np.asarray(t, float)
    P = moving_average(t, _finite_2d("pressure", pressure), smooth_s)
    sel = t >= t_open
    if t_end is not None:
        sel &= t <= t_end
    if sel.sum() < 1:
        raise ValueError(f"t_open: no sample after the outlet opened at {t_open} s")
    return P[sel].max(axis=0)


@dataclass(frozen=True)
class Overpressure:
    """γ = P_nd / P_ns [1].

    gamma : max over bands of P_nd divided by max over bands of P_ns (seed's eq. 9).
    gamma_per_band : P_nd,k / P_ns,k per band (NaN where P_ns,k = 0).
    band_of_max_static : index of the band with the largest P_ns.
    band_of_max_gamma : index of the band with the largest γ_k.
    """

    gamma: float
    gamma_per_band: np.ndarray
    band_of_max_static: int
    band_of_max_gamma: int


def overpressure_coefficient(p_static, p_dynamic_max) -> Overpressure:
    """Overpressure coefficient γ = P_nd / P_ns (seed 001, eq. 9).

    Parameters
    ----------
    p_static : (k,) [Pa]      static wall pressure per band.
    p_dynamic_max : (k,) [Pa] largest wall pressure during discharge per band.
    """
    ps = np.asarray(p_static, float).ravel()
    pd = np.asarray(p_dynamic_max, float).ravel()
    if ps.shape != pd.shape or ps.size == 0:
        raise ValueError("p_dynamic_max: must have the (non-empty) shape of p_static")
    if not (np.all(np.isfinite(ps)) and np.all(np.isfinite(pd))):
        raise ValueError("p_static, p_dynamic_max: contain NaN or inf")
    if ps.max() <= 0:
        raise ValueError("p_static: no band carries a positive static pressure")
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(ps > 0, pd / np.where(ps > 0, ps, 1.0), np.nan)
    return Overpressure(float(pd.max() / ps.max()), per, int(np.argmax(ps)),
                        int(np.nanargmax(per)) if np.any(np.isfinite(per)) else -1)


# ---------------------------------------------------------------------------------------------
# the wall-pressure field: rings -> any band layout
# ---------------------------------------------------------------------------------------------
#: the smoothing windows [s] of the P_nd sensitivity (0 = the record itself: each record is the
#: mean ring force over one record interval, about 50 steps)
SMOOTHING_WINDOWS_S = (0.0, 0.01, 0.02, 0.05)
PAPER_BAND_CENTRE_M = 0.08   # the seed's band of the maximum and of the overpressure (H_z = 80 mm)


def ring_band_shares(ring_edges, band_edges, diameter: float, outlet_diameter: float,
                     hopper_angle_deg: float) -> np.ndarray:
    """Share (n_rings, n_bands) [1] of each ring's wall area that lies in each band.

    Rings and bands are height intervals [m] of the silo wall (``ring_edges``,
    ``band_edges``: increasing).  A band edge that falls inside a ring splits it by wall
    area (the ring's pressure taken as uniform); edges on ring edges give shares 0 or 1
    exactly.  ValueError naming ``band_edges`` for a band outside the rings."""
    re_ = np.asarray(ring_edges, float).ravel()
    be = np.asarray(band_edges, float).ravel()
    if len(re_) < 2 or np.any(np.diff(re_) <= 0):
        raise ValueError("ring_edges: need >= 2 increasing heights")
    if len(be) < 2 or not np.all(np.isfinite(be)) or np.any(np.diff(be) <= 0):
        raise ValueError(f"band_edges: need >= 2 increasing finite heights, got {list(be)}")
    if be[0] < re_[0] - 1e-9 or be[-1] > re_[-1] + 1e-9:
        raise ValueError(f"band_edges: {be[0]:.4g}-{be[-1]:.4g} m reach outside the rings "
                         f"({re_[0]:.4g}-{re_[-1]:.4g} m): a band edge outside the silo or above the rings")
    from silolib.geometry.cylinder import wall_area_between
    ring_a = wall_area_between(re_[:-1], re_[1:], diameter, outlet_diameter, hopper_angle_deg)
    lo = np.maximum(re_[:-1, None], be[None, :-1])
    hi = np.minimum(re_[1:, None], be[None, 1:])
    part = wall_area_between(lo, hi, diameter, outlet_diameter, hopper_angle_deg)
    return part / ring_a[:, None]


def band_pressure_from_rings(ring_force, ring_area, shares) -> np.ndarray:
    """Band pressure [Pa] = Σ_k share_k F_k / Σ_k share_k A_k from ring forces [N]
    (n_rings,) or (n_times, n_rings) and ring areas [m^2]."""
    f = np.asarray(ring_force, float)
    a = np.asarray(ring_area, float) @ np.asarray(shares, float)
    if np.any(a <= 0):
        raise ValueError("band_edges: a band holds no wall area")
    return (f @ shares) / a


def band_containing(band_edges, z: float) -> int:
    """Index of the band [edges k, k+1) that contains the height ``z`` [m]; -1 if none."""
    e = np.asarray(band_edges, float)
    k = int(np.searchsorted(e, z, side="right") - 1)
    return k if 0 <= k < len(e) - 1 else -1


@dataclass(frozen=True)
class GammaReadings:
    """Eq. 9 read four ways, over one band layout.

    p_ns, p_nd : (k,) [Pa] per band (P_nd at the smoothing ``smooth_s``).
    gamma_per_band : γ_k = P_nd,k / P_ns,k.
    band_of_static_max : k of the largest P_ns; gamma_at_static_max_band : γ there (the
        paper's reading: maximum and overpressure in the same band).
    band_at_80mm : the band containing H_z = 80 mm (the seed's band); gamma_at_80mm : γ there.
    gamma_max_over_max : max_k P_nd / max_k P_ns (our earlier reading, possibly two bands).
    """

    p_ns: np.ndarray
    p_nd: np.ndarray
    smooth_s: float
    gamma_per_band: np.ndarray
    band_of_static_max: int
    gamma_at_static_max_band: float
    band_at_80mm: int
    gamma_at_80mm: float
    gamma_max_over_max: float


def gamma_readings(p_static, p_dynamic_max, band_edges, smooth_s: float) -> GammaReadings:
    """Eq. 9 (γ = P_nd / P_ns) per band, in the band of the static maximum, in the band
    of H_z = 80 mm and as max/max (:class:`GammaReadings`)."""
    op = overpressure_coefficient(p_static, p_dynamic_max)
    k80 = band_containing(band_edges, PAPER_BAND_CENTRE_M)
    g80 = float(op.gamma_per_band[k80]) if k80 >= 0 else float("nan")
    return GammaReadings(np.asarray(p_static, float), np.asarray(p_dynamic_max, float), float(smooth_s),
                         op.gamma_per_band, op.band_of_max_static,
                         float(op.gamma_per_band[op.band_of_max_static]), k80, g80, op.gamma)


def static_maximum_height(ring_edges, ring_pressure, smooth_rings: int = 3) -> float:
    """Height [m] of the largest static wall pressure on the ring field: the centre of the
    ring with the largest running mean over ``smooth_rings`` neighbouring rings (single
    rings under a grain are noisy)."""
    e = np.asarray(ring_edges, float)
    p = np.asarray(ring_pressure, float)
    if len(p) != len(e) - 1:
        raise ValueError("ring_pressure: needs one value per ring")
    k = max(1, int(smooth_rings))
    sm = np.convolve(p, np.ones(k) / k, mode="same")
    i = int(np.argmax(sm))
    return float(0.5 * (e[i] + e[i + 1]))


# ---------------------------------------------------------------------------------------------
# silo theory for the static state: Janssen and EN 1991-4 (pure functions; SI units)
# ---------------------------------------------------------------------------------------------
def _positive(**kw):
    for name, v in kw.items():
        if not (isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")


def lateral_pressure_ratio(phi_deg: float, factor: float = 1.1) -> float:
    """K = factor · (1 − sin φ) [1]: with ``factor`` = 1.1, EN 1991-4:2006 §4.2.2's estimate
    of the mean lateral pressure ratio K_m from the angle of internal friction φ_im (1.1
    times Jaky's at-rest K_0 = 1 − sin φ, the 1.1 for the wall friction); ``factor`` = 1
    is Jaky's K_0 itself."""
    if not (math.isfinite(phi_deg) and 0 < phi_deg < 90):
        raise ValueError(f"phi_deg: must be in (0, 90) deg, got {phi_deg!r}")
    _positive(factor=factor)
    return factor * (1.0 - math.sin(math.radians(phi_deg)))


def janssen_depth(area: float, perimeter: float, K: float, mu: float) -> float:
    """Janssen's characteristic depth z_o = A / (K μ U) [m] (EN 1991-4:2006 §5.2.1.1)."""
    _positive(area=area, perimeter=perimeter, K=K, mu=mu)
    return area / (K * mu * perimeter)


def janssen_pressures(depth, unit_weight: float, area: float, perimeter: float, K: float, mu: float) -> dict:
    """Filling pressures of a slender silo (Janssen 1895; EN 1991-4:2006 §5.2.1.1):
    p_hf = p_ho Y_J, p_wf = μ p_ho Y_J, p_vf = p_ho Y_J / K, with p_ho = γ K z_o,
    z_o = A / (K μ U), Y_J = 1 − exp(−z / z_o).

    depth : z below the equivalent surface [m] (array; 0 above it); unit_weight γ [N/m^3];
    area A [m^2], perimeter U [m] of the cross-section; K [1]; μ wall friction [1].
    Returns dict of arrays [Pa]: ``p_h`` (normal on the wall), ``p_w`` (wall friction
    traction), ``p_v`` (mean vertical stress), and ``z_o`` [m]."""
    _positive(unit_weight=unit_weight)
    z0 = janssen_depth(area, perimeter, K, mu)
    z = np.clip(np.asarray(depth, float), 0.0, None)
    p_ho = unit_weight * K * z0
    yj = -np.expm1(-z / z0)
    return dict(p_h=p_ho * yj, p_w=mu * p_ho * yj, p_v=p_ho * yj / K, z_o=z0)


def hydrostatic_lateral_pressure(depth, unit_weight: float, K: float):
    """K γ z [Pa]: the lateral pressure with no wall friction (μ → 0 limit of Janssen)."""
    _positive(unit_weight=unit_weight, K=K)
    return K * unit_weight * np.clip(np.asarray(depth, float), 0.0, None)


def en_intermediate_pressures(depth, unit_weight: float, area: float, perimeter: float, K: float, mu: float,
                              h_o: float) -> dict:
    """Filling pressures of a silo of low or intermediate slenderness (EN 1991-4:2006
    §5.3.1.1; 1 < h_c/d_c < 2 here): p_hf = p_ho Y_R, p_wf = μ p_hf, p_vf = γ z_V with
    p_ho = γ K z_o, z_o = A/(K μ U),
    Y_R(z) = 1 − {(z − h_o)/(z_o − h_o) + 1}^n,  n = −(1 + tan φ_r)(1 − h_o/z_o),
    z_V = h_o − [z_o − h_o − (z + z_o − 2 h_o)^(n+1) / (z_o − h_o)^n] / (n + 1),
    no wall contact above h_o (Y_R = 0, z_V = z).  ``h_o`` [m] is the height of the
    highest solid-wall contact below the equivalent surface (r tan φ_r / 3 for a
    symmetric heap of repose angle φ_r; 0 for a flat surface).  At n = −1 (flat surface)
    z_V takes its limit h_o + (z_o − h_o) ln{(z − h_o)/(z_o − h_o) + 1}.

    φ_r enters only through h_o: tan φ_r = 3 h_o / r with r = 2A/U.  Returns dict of
    arrays [Pa] ``p_h``, ``p_w``, ``p_v`` and ``z_o``, ``n``."""
    _positive(unit_weight=unit_weight)
    z0 = janssen_depth(area, perimeter, K, mu)
    r = 2.0 * area / perimeter
    if not (math.isfinite(h_o) and 0.0 <= h_o < z0):
        raise ValueError(f"h_o: must be in [0, z_o = {z0:.4g}) m, got {h_o!r}")
    tan_phi_r = 3.0 * h_o / r
    n = -(1.0 + tan_phi_r) * (1.0 - h_o / z0)
    z = np.clip(np.asarray(depth, float), 0.0, None)
    a = z0 - h_o
    below = z > h_o
    q = np.where(below, (z - h_o) / a + 1.0, 1.0)
    yr = np.where(below, 1.0 - q ** n, 0.0)
    if abs(n + 1.0) < 1e-9:
        zv = h_o + a * np.log(q)
    else:
        zv = h_o - (a - a * q ** (n + 1.0)) / (n + 1.0)
    zv = np.where(below, zv, z)
    p_ho = unit_weight * K * z0
    return dict(p_h=p_ho * yr, p_w=mu * p_ho * yr, p_v=unit_weight * zv, z_o=z0, n=n)


@dataclass(frozen=True)
class HopperFillingPressures:
    """EN 1991-4 filling pressures in a conical hopper at heights ``x`` above its apex."""

    x: np.ndarray          # [m] height above the (virtual) apex
    p_v: np.ndarray        # [Pa] mean vertical stress
    p_n: np.ndarray        # [Pa] normal pressure on the hopper wall
    p_t: np.ndarray        # [Pa] friction traction on the hopper wall
    steep: bool            # EN's classification (6.1)
    mu_eff: float          # [1] the (mobilised) wall friction used
    F: float               # [1] p_n / p_v
    n: float               # [1] the exponent of p_v


def hopper_filling_pressures(x, apex_height: float, unit_weight: float, beta_deg: float, K: float, mu_h: float,
                             p_vft: float, *, b: float = 0.2, S: float = 2.0) -> HopperFillingPressures:
    """Filling pressures in a hopper (EN 1991-4:2006 §6.3.2 steep, §6.4.2 shallow).

    Steep when tan β < (1 − K) / (2 μ_h) (6.1), else shallow.  Mean vertical stress at
    height x above the apex (h_h = ``apex_height``, apex to transition):
        p_v = γ h_h/(n − 1) · [(x/h_h) − (x/h_h)^n] + p_vft (x/h_h)^n
    (limit n → 1: γ h_h (x/h_h)(−ln(x/h_h)) + p_vft (x/h_h)), with
    steep (filling):   F = 1 − b / (1 + tan β / μ_h),   n = S (1 − b) μ_h cot β,     μ = μ_h;
    shallow (filling): μ_heff = (1 − K) / (2 tan β) (6.26), F = 1 − b / (1 + tan β / μ_heff) (6.27),
                       n = S (1 − b) μ_heff cot β (6.28);
    p_n = F p_v, p_t = μ F p_v.  b = 0.2 (EN's empirical coefficient), S = 2 for a cone.

    x [m] (array, 0 < x ≤ h_h); β [deg] the apex half-angle from the vertical; K, μ_h [1];
    p_vft [Pa] the mean vertical stress at the transition after filling (C_b p_vf, 6.2)."""
    _positive(apex_height=apex_height, unit_weight=unit_weight, K=K, mu_h=mu_h, S=S)
    if not (math.isfinite(beta_deg) and 0 < beta_deg < 90):
        raise ValueError(f"beta_deg: must be in (0, 90) deg, got {beta_deg!r}")
    if not (math.isfinite(p_vft) and p_vft >= 0):
        raise ValueError(f"p_vft: must be finite and >= 0 Pa, got {p_vft!r}")
    if not (0 <= b < 1):
        raise ValueError(f"b: must be in [0, 1), got {b!r}")
    x = np.asarray(x, float)
    if np.any(x <= 0) or np.any(x > apex_height * (1 + 1e-9)):
        raise ValueError(f"x: must lie in (0, h_h = {apex_height:.4g}] m above the apex")
    tb = math.tan(math.radians(beta_deg))
    steep = tb < (1.0 - K) / (2.0 * mu_h)
    mu = mu_h if steep else (1.0 - K) / (2.0 * tb)
    F = 1.0 - b / (1.0 + tb / mu)
    n = S * (1.0 - b) * mu / tb
    r = x / apex_height
    if abs(n - 1.0) < 1e-9:
        shape = -r * np.log(r)
    else:
        shape = (r - r ** n) / (n - 1.0)
    pv = unit_weight * apex_height * shape + p_vft * r ** n
    return HopperFillingPressures(x, pv, F * pv, mu * F * pv, bool(steep), float(mu), float(F), float(n))


# ---- the measured inputs of the theory ----------------------------------------------------------
def bulk_density_in_cylinder(positions, masses, diameter: float, z_lo: float, z_hi: float) -> float:
    """Bulk density [kg/m^3]: mass of the grains whose centres lie in z_lo < z < z_hi [m]
    over the cylinder's volume there, π D²/4 (z_hi − z_lo) (keep the window clear of the
    transition and of the free surface by a grain or two)."""
    x = np.asarray(positions, float).reshape(-1, 3)
    m = np.asarray(masses, float).ravel()
    if len(m) != len(x):
        raise ValueError("masses: need one per position")
    if not z_hi > z_lo:
        raise ValueError(f"z_hi: {z_hi} m must exceed z_lo {z_lo} m (the bed is too shallow for a window)")
    sel = (x[:, 2] > z_lo) & (x[:, 2] < z_hi)
    return float(m[sel].sum() / (math.pi * 0.25 * diameter ** 2 * (z_hi - z_lo)))


def equivalent_surface_height(bed_mass: float, bulk_density: float, diameter: float, outlet_diameter: float,
                              hopper_angle_deg: float) -> float:
    """Height [m] of the flat surface below which the silo holds ``bed_mass`` [kg] at
    ``bulk_density`` [kg/m^3] (EN 1991-4's equivalent surface of a level fill)."""
    _positive(bed_mass=bed_mass, bulk_density=bulk_density)
    from silolib.geometry.cylinder import hopper_height, silo_volume_below
    vol = bed_mass / bulk_density
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    cone = silo_volume_below(hh, diameter, outlet_diameter, hopper_angle_deg)
    if vol > cone:
        return hh + (vol - cone) / (math.pi * 0.25 * diameter ** 2)
    lo, hi = 0.0, hh
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if silo_volume_below(mid, diameter, outlet_diameter, hopper_angle_deg) < vol else (lo, mid)
    return 0.5 * (lo + hi)


def mean_vertical_stress(z, positions, masses, ring_edges, ring_shear_vertical, diameter: float,
                         gravity: float = 9.81) -> np.ndarray:
    """Mean vertical stress σ_v(z) [Pa] across the cylinder at heights ``z`` [m], from the
    static force balance of the grains above z: σ_v A = W(> z) − Σ (wall's vertical
    support above z), with W the weight of the grains whose centres lie above z and the
    wall's support the vertical shear force [N] of the rings wholly above z (the cylinder
    rings' down-slope shear).  Exact at rest, to a grain's share at the cut."""
    x = np.asarray(positions, float).reshape(-1, 3)
    m = np.asarray(masses, float).ravel()
    e = np.asarray(ring_edges, float)
    fs = np.asarray(ring_shear_vertical, float)
    if len(fs) != len(e) - 1:
        raise ValueError("ring_shear_vertical: needs one value per ring")
    zz = np.atleast_1d(np.asarray(z, float))
    area = math.pi * 0.25 * diameter ** 2
    out = []
    for zi in zz:
        w = gravity * m[x[:, 2] > zi].sum()
        support = fs[e[:-1] >= zi - 1e-12].sum()
        out.append((w - support) / area)
    return np.array(out)


@dataclass(frozen=True)
class StaticTheory:
    """The static wall pressures against Janssen / EN 1991-4, band by band.

    inputs : the numbers used and where they come from (dict of value, unit, source).
    band_edges [m]; p_dem [Pa] per band (static mean of the rings);
    theory : {name: (k,) [Pa]} per band (cylinder: Janssen / EN intermediate with each K,
        and K γ z; hopper bands: EN 1991-4 hopper filling formulas);
    ratio : {name: p_dem / theory}; position : (p_dem − p_Janssen) / (K γ z − p_Janssen)
        per band with the EN K (0 = Janssen, 1 = no wall friction; cylinder bands only);
    k_wall, mu_mobilised : per band, measured from the rings and the force balance
        (K = p_w / σ_v, μ = τ_w / p_w; NaN in hopper bands for K).
    """

    inputs: dict
    band_edges: np.ndarray
    p_dem: np.ndarray
    theory: dict
    ratio: dict
    position: np.ndarray
    k_wall: np.ndarray
    mu_mobilised: np.ndarray


#: EN 1991-4:2006 Annex E, Table E.1, soybeans: angle of internal friction φ_im [deg] (K_m = 0.63
#: there = 1.1 (1 − sin 25°)); the comparison's K for "the material"
EN_SOYBEAN_PHI_IM_DEG = 25.0
#: the bed window for the bulk density: this many grain sizes clear of the transition and the surface
DENSITY_WINDOW_MARGIN_GRAINS = 2.0
#: the transition-aligned band layout (40 mm bands with an edge on the cone/cylinder transition at
#: 85 mm, all on the 10 mm ring grid): cone 5-45, 45-85; cylinder 85-125, ... (mm)
TRANSITION_BAND_EDGES_MM = "5,45,85,125,165,245,325,405"


def static_theory(*, ring_edges, ring_area, ring_normal_force, ring_shear_force, positions, masses,
                  band_edges, diameter: float, outlet_diameter: float, hopper_angle_deg: float,
                  grain_size: float, wall_friction: float, grain_friction: float, heap_angle_deg: float = 0.0,
                  phi_im_deg: float = EN_SOYBEAN_PHI_IM_DEG, gravity: float = 9.81) -> StaticTheory:
    """The static wall pressures of the rings (static means: normal force [N] and down-slope
    shear [N] per ring) against Janssen / EN 1991-4 over ``band_edges`` [m]
    (:class:`StaticTheory`).

    Inputs measured in the run: the bulk density in the cylinder (grain centres more than
    DENSITY_WINDOW_MARGIN_GRAINS grain sizes from the transition and from the top of the
    bed, the 98th percentile of the centres), the bed mass (centres above the outlet
    plane) and from both the equivalent surface height h_eq; the heap angle (h_o of EN's
    intermediate-slenderness formula; negative angles taken as a flat surface).  Taken:
    μ_w = ``wall_friction`` (the DEM's grain-wall friction); K = 1.1 (1 − sin φ_im) with
    φ_im = ``phi_im_deg`` (EN 1991-4 Table E.1 soybeans) and Jaky's 1 − sin φ with φ =
    atan(``grain_friction``) (the DEM's grain-grain friction).  Per ring: a cylinder ring
    at depth h_eq − z gets Janssen (slender silo), EN's intermediate-slenderness pressure
    and K γ z; a hopper ring EN's hopper filling pressure p_n fed with the cylinder's p_v
    at the transition (C_b = 1) of the same reading.  Band values are wall-area means of
    the rings (:func:`ring_band_shares`)."""
    from silolib.geometry.cylinder import hopper_height
    e = np.asarray(ring_edges, float)
    fn = np.asarray(ring_normal_force, float)
    fs = np.asarray(ring_shear_force, float)
    ra = np.asarray(ring_area, float)
    x = np.asarray(positions, float).reshape(-1, 3)
    m = np.asarray(masses, float).ravel()
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    r = 0.5 * diameter
    in_bed = x[:, 2] > 0
    bed_mass = float(m[in_bed].sum())
    z_top = float(np.percentile(x[in_bed, 2], 98)) if in_bed.any() else 0.0
    margin = DENSITY_WINDOW_MARGIN_GRAINS * grain_size
    rho_b = bulk_density_in_cylinder(x, m, diameter, hh + margin, z_top - margin)
    h_eq = equivalent_surface_height(bed_mass, rho_b, diameter, outlet_diameter, hopper_angle_deg)
    h_c = h_eq - hh
    if h_c <= 0:
        raise ValueError(f"positions: the bed's equivalent surface ({h_eq:.4g} m) does not reach the cylinder")
    gam = rho_b * gravity
    A, U = math.pi * r * r, 2 * math.pi * r
    Ks = {"EN": lateral_pressure_ratio(phi_im_deg, 1.1),
          "Jaky_grain": lateral_pressure_ratio(math.degrees(math.atan(grain_friction)), 1.0)}
    h_o = r * math.tan(math.radians(max(heap_angle_deg, 0.0))) / 3.0 if math.isfinite(heap_angle_deg) else 0.0
    beta = 90.0 - hopper_angle_deg
    h_h = r / math.tan(math.radians(beta))           # apex (virtual, below the outlet) to transition
    mid = 0.5 * (e[:-1] + e[1:])
    cyl = mid >= hh
    depth = h_eq - mid
    ring_theory = {}
    for kname, K in Ks.items():
        jan = janssen_pressures(depth, gam, A, U, K, wall_friction)
        eni = en_intermediate_pressures(depth, gam, A, U, K, wall_friction, min(h_o, 0.5 * jan["z_o"]))
        pv_t_j = float(janssen_pressures(h_c, gam, A, U, K, wall_friction)["p_v"])
        pv_t_e = float(en_intermediate_pressures(h_c, gam, A, U, K, wall_friction,
                                                 min(h_o, 0.5 * jan["z_o"]))["p_v"])
        xh = np.clip(mid + (h_h - hh), 1e-9, h_h)
        hop_j = hopper_filling_pressures(xh, h_h, gam, beta, K, wall_friction, pv_t_j).p_n
        hop_e = hopper_filling_pressures(xh, h_h, gam, beta, K, wall_friction, pv_t_e).p_n
        hop_h = hopper_filling_pressures(xh, h_h, gam, beta, K, wall_friction, gam * h_c).p_n
        ring_theory[f"janssen_K_{kname}"] = np.where(cyl, jan["p_h"], hop_j)
        ring_theory[f"en_intermediate_K_{kname}"] = np.where(cyl, eni["p_h"], hop_e)
        ring_theory[f"k_hydrostatic_K_{kname}"] = np.where(cyl, hydrostatic_lateral_pressure(depth, gam, K), hop_h)
    be = np.asarray(band_edges, float)
    sh = ring_band_shares(e, be, diameter, outlet_diameter, hopper_angle_deg)
    wa = ra[:, None] * sh
    band_area = wa.sum(axis=0)
    p_dem = (fn @ sh) / band_area
    theory = {k: (v @ wa) / band_area for k, v in ring_theory.items()}
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = {k: np.where(v > 0, p_dem / v, np.nan) for k, v in theory.items()}
        pj, ph = theory["janssen_K_EN"], theory["k_hydrostatic_K_EN"]
        band_cyl = be[:-1] >= hh - 1e-9
        position = np.where(band_cyl & (ph > pj), (p_dem - pj) / (ph - pj), np.nan)
        mu_mob = (fs @ sh) / (fn @ sh)
    # K_wall = p_w / σ_v at each cylinder band's mid-height (σ_v from the force balance)
    bmid = 0.5 * (be[:-1] + be[1:])
    sv = mean_vertical_stress(bmid, x[in_bed], m[in_bed], e, np.where(cyl, fs, 0.0), diameter, gravity)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_wall = np.where(band_cyl & (sv > 0), p_dem / sv, np.nan)
    inputs = dict(
        bulk_density_kg_m3=dict(value=rho_b, unit="kg/m^3", source=f"grain mass over volume of the cylinder between "
                                f"{hh + margin:.3f} and {z_top - margin:.3f} m (this run, at the opening)"),
        unit_weight_N_m3=dict(value=gam, unit="N/m^3", source="bulk density x g"),
        bed_mass_kg=dict(value=bed_mass, unit="kg", source="grains above the outlet plane at the opening (this run; "
                         "a sector's own share)"),
        equivalent_surface_m=dict(value=h_eq, unit="m", source="height of the level surface holding the bed mass at "
                                  "the bulk density"),
        cylinder_fill_height_m=dict(value=h_c, unit="m", source="equivalent surface minus the transition"),
        slenderness_hc_over_dc=dict(value=h_c / diameter, unit="1", source="EN 1991-4 1.5.45: 1-2 intermediate, "
                                    ">= 2 slender (Janssen)"),
        wall_friction=dict(value=wall_friction, unit="1", source="the DEM's grain-wall friction (seed Table 1)"),
        K_EN=dict(value=Ks["EN"], unit="1", source=f"1.1 (1 - sin {phi_im_deg:g} deg), EN 1991-4 4.2.2 with phi_im "
                  "of soybeans (Table E.1; K_m = 0.63 there)"),
        K_Jaky_grain=dict(value=Ks["Jaky_grain"], unit="1", source=f"1 - sin(atan {grain_friction:g}): the DEM's "
                          "grain-grain friction taken as the bulk's"),
        h_o_m=dict(value=h_o, unit="m", source="r tan(heap angle) / 3 (EN 1991-4 5.3.1.1; the measured heap, 0 if flat)"),
        janssen_depth_K_EN_m=dict(value=janssen_depth(A, U, Ks["EN"], wall_friction), unit="m",
                                  source="z_o = A / (K mu U) = r / (2 K mu)"),
        hopper_apex_height_m=dict(value=h_h, unit="m", source="r / tan(beta): virtual apex to the transition"),
        hopper_class=dict(value="steep" if math.tan(math.radians(beta)) < (1 - Ks["EN"]) / (2 * wall_friction)
                          else "shallow", unit="", source="EN 1991-4 (6.1) with K_EN, mu_w"),
    )
    return StaticTheory(inputs, be, p_dem, theory, ratio, position, k_wall, mu_mob)


def tube_contents_left_fraction(initial_positions, tube_index_at_opening, final_positions, final_index,
                                tube_radius: float, tube_bottom: float, tube_top: float) -> float:
    """Share [1] of the clumps inside the tube at the opening (rows ``tube_index_at_opening``
    of the initial positions) that are no longer inside it at the end of the record
    (discharged, or out through the holes or the bottom): 1 = the tube emptied, 0 = its
    contents never moved out.  NaN when the tube held nothing."""
    idx = np.asarray(tube_index_at_opening, int).ravel()
    if not len(idx):
        return float("nan")
    fin = np.asarray(final_positions, float).reshape(-1, 3)
    fidx = np.asarray(final_index, int).ravel()
    if len(fin) != len(fidx):
        raise ValueError("final_index: needs one row per final position")
    inside = (np.hypot(fin[:, 0], fin[:, 1]) < tube_radius) & (fin[:, 2] > tube_bottom) & (fin[:, 2] < tube_top)
    still = np.isin(idx, fidx[inside]).sum()
    return float(1.0 - still / len(idx))


def bed_height_after(discharged_mass, bed_mass: float, bulk_density: float, diameter: float,
                     outlet_diameter: float, hopper_angle_deg: float):
    """Equivalent surface height [m] of the bed left after ``discharged_mass`` [kg] (array)
    has gone, at the static bulk density (a level surface holding the rest)."""
    md = np.atleast_1d(np.asarray(discharged_mass, float))
    out = np.array([equivalent_surface_height(max(bed_mass - v, 1e-12), bulk_density, diameter, outlet_diameter,
                                              hopper_angle_deg) for v in md])
    return out if np.ndim(discharged_mass) else float(out[0])


def funnel_onset(ts, mfi, t_open: float, startup_s: float = MFI_STARTUP_S, window_s: float = 0.2,
                 threshold: float = MFI_THRESHOLD):
    """First time [s] after the start-up at which the MFI, averaged over ``window_s`` [s]
    of snapshots, falls below ``threshold`` (mass -> funnel flow); NaN if it never does
    in the record (or it starts below: the flow was never mass flow after the start-up)."""
    t = np.asarray(ts, float)
    v = np.asarray(mfi, float)
    ok = np.isfinite(v) & (t >= t_open + startup_s)
    t, v = t[ok], v[ok]
    if len(t) < 2:
        return float("nan")
    mean = np.array([v[(t >= ti - 0.5 * window_s) & (t <= ti + 0.5 * window_s)].mean() for ti in t])
    above = mean > threshold
    if not above[0]:
        return float("nan")
    below = np.nonzero(~above)[0]
    return float(t[below[0]]) if len(below) else float("nan")


# ---------------------------------------------------------------------------------------------
# mass flow index
# ---------------------------------------------------------------------------------------------
def mfi_cell_speeds(pos, vel, wall_radius: float, heights, cell_size: float = 0.025):
    """Mean speed [m/s] of the grains in the wall cells and the centre cells of a
    central slice (seed 001, Fig. 13).

    At each height h_k [m] there are two wall cells (|x| in [R − cell, R], |z − h_k| <
    cell/2, one each side) and one centre cell (|x| < cell/2).  The slice itself
    (|y| < half thickness) is selected by the caller.  Returns (v_wall, v_centre), each
    (len(heights),), NaN where a cell holds no grain.
    """
    x = np.asarray(pos, float).reshape(-1, 3)
    v = np.asarray(vel, float).reshape(-1, 3)
    if len(x) != len(v):
        raise ValueError("vel: must have the length of pos")
    speed = np.linalg.norm(v, axis=1)
    ax = np.abs(x[:, 0])
    vw, vc = [], []
    for h in np.asarray(heights, float).ravel():
        row = np.abs(x[:, 2] - h) < 0.5 * cell_size
        w = row & (ax >= wall_radius - cell_size) & (ax <= wall_radius)
        c = row & (ax < 0.5 * cell_size)
        vw.append(speed[w].mean() if w.any() else np.nan)
        vc.append(speed[c].mean() if c.any() else np.nan)
    return np.array(vw), np.array(vc)


def mass_flow_index(v_wall, v_centre, min_centre_speed: float = 1e-3):
    """MFI = v_wall / v_centre [1] (seed 001, eq. 8, with the physical definition: the
    seed's text swaps the names).  Scalars or arrays; NaN where v_centre <
    ``min_centre_speed`` [m/s] (the bed at rest has no MFI) or either is NaN."""
    vw = np.asarray(v_wall, float)
    vc = np.asarray(v_centre, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(np.isfinite(vw) & np.isfinite(vc) & (vc >= min_centre_speed), vw / vc, np.nan)
    return out if out.ndim else float(out)


def flow_regime(mfi: float) -> str:
    """"mass" if MFI > 0.3, "funnel" if below (seed 001); ValueError for NaN."""
    if not math.isfinite(mfi):
        raise ValueError("mfi: is NaN (no moving grains in the cells?)")
    return "mass" if mfi > MFI_THRESHOLD else "funnel"


def mfi_time_series(slice_time, slice_offset, slice_pos, slice_vel, wall_radius: float,
                    heights, cell_size: float = 0.025):
    """MFI per snapshot (over all heights: Σ v_wall / Σ v_centre over heights where
    both cells hold grains) and per snapshot and height.  Returns (t, mfi (n,),
    mfi_by_height (n, k), v_wall (n, k), v_centre (n, k))."""
    t = np.asarray(slice_time, float)
    off = np.asarray(slice_offset, int)
    if len(off) != len(t) + 1:
        raise ValueError("slice_offset: must have len(slice_time) + 1 entries")
    k = len(np.atleast_1d(heights))
    VW, VC = np.full((len(t), k), np.nan), np.full((len(t), k), np.nan)
    for i in range(len(t)):
        sl = slice(off[i], off[i + 1])
        VW[i], VC[i] = mfi_cell_speeds(slice_pos[sl], slice_vel[sl], wall_radius, heights, cell_size)
    by_h = mass_flow_index(VW, VC)
    both = np.isfinite(VW) & np.isfinite(VC)
    sw = np.where(both, VW, 0.0).sum(axis=1)
    sc = np.where(both, VC, 0.0).sum(axis=1)
    total = mass_flow_index(np.where(both.any(axis=1), sw, np.nan), np.where(both.any(axis=1), sc, np.nan))
    return t, np.atleast_1d(total), by_h, VW, VC


# ---------------------------------------------------------------------------------------------
# discharge time
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DischargeTime:
    """Time [s] for ``fraction`` of the bed mass to leave, and whether it was
    extrapolated at the mean flow rate [kg/s] of the recorded discharge."""

    time_s: float
    extrapolated: bool
    flow_rate_kg_per_s: float
    fraction: float


def discharge_time(t, m, bed_mass: float, fraction: float = DISCHARGE_FRACTION) -> DischargeTime:
    """Discharge time [s] from the cumulative discharged mass m(t) [kg] (t from the
    opening).  If the run ended before ``fraction`` of ``bed_mass`` [kg] left, the
    time is extrapolated linearly from the last recorded point at the flow rate fitted
    on the second half of the recorded outflow (steady Beverloo flow, independent of
    the head: exact for a constant rate, an underestimate when the rate falls at the
    end of a funnel-flow discharge)."""
    t = np.asarray(t, float)
    m = np.asarray(m, float)
    if bed_mass <= 0:
        raise ValueError(f"bed_mass: must be > 0 kg, got {bed_mass!r}")
    T = discharge.emptying_time(t, m, bed_mass, fraction)
    m_end = float(m[-1]) if len(m) else 0.0
    rate = float("nan")
    if m_end > 0 and len(t) >= 4:
        try:
            rate = discharge.mass_flow_rate(t, m, m_end, window=(0.5, 1.0)).rate_kg_per_s
        except ValueError:
            rate = float("nan")
    if math.isfinite(T):
        return DischargeTime(T, False, rate, fraction)
    if not (math.isfinite(rate) and rate > 0):
        return DischargeTime(float("nan"), True, rate, fraction)
    return DischargeTime(float(t[-1] + (fraction * bed_mass - m_end) / rate), True, rate, fraction)


def longest_outflow_pause(exit_times, t_open: float, t_end: float) -> float:
    """Longest interval [s] without a clump leaving, from the first exit (the first clumps
    need a while to fall below the exit plane) through the exits ``exit_times`` [s] to the
    end of the record ``t_end`` [s]; the whole window from ``t_open`` [s] if none left.
    A pause much longer than the time a clump needs to pass the outlet means an arch
    clogged it."""
    t = np.sort(np.asarray(exit_times, float))
    t = t[(t >= t_open) & (t <= t_end)]
    if not len(t):
        return float(t_end - t_open)
    return float(np.max(np.diff(np.r_[t, t_end])))


def outlet_state(pause_s: float, recorded_s: float) -> str:
    """"clogged" when the outflow paused for more than CLOG_PAUSE_FRACTION of the
    recorded discharge, "intermittent" above INTERMITTENT_PAUSE_FRACTION, else "flowing"."""
    if recorded_s <= 0:
        return "flowing"
    f = pause_s / recorded_s
    return "clogged" if f > CLOG_PAUSE_FRACTION else "intermittent" if f > INTERMITTENT_PAUSE_FRACTION else "flowing"


def equivalent_diameter(volume_m3: float) -> float:
    """Diameter [m] of the sphere of the same volume: d = (6 V / π)^(1/3)."""
    if not (volume_m3 > 0 and math.isfinite(volume_m3)):
        raise ValueError(f"volume_m3: must be finite and > 0, got {volume_m3!r}")
    return (6.0 * volume_m3 / math.pi) ** (1.0 / 3.0)


def beverloo_time_to_grain_size(time_s: float, outlet_diameter: float, d_from: float, d_to: float,
                                k: float = 1.5) -> float:
    """Discharge time [s] of grains of diameter ``d_to`` [m] from that of grains of
    ``d_from`` [m] at the same mass and outlet D [m], by Beverloo's empty-annulus
    correction: T_to = T_from · ((D − k d_from) / (D − k d_to))^{5/2}
    (:func:`analysis.discharge.beverloo_orifice_flow_rate`; C and ρ_B assumed equal)."""
    w_from = discharge.beverloo_orifice_flow_rate(1.0, outlet_diameter, d_from, C=1.0, k=k)
    w_to = discharge.beverloo_orifice_flow_rate(1.0, outlet_diameter, d_to, C=1.0, k=k)
    if w_from <= 0 or w_to <= 0:
        raise ValueError("d_from, d_to: the outlet is smaller than k grain diameters")
    return float(time_s * w_from / w_to)


# ---------------------------------------------------------------------------------------------
# one run -> one case
# ---------------------------------------------------------------------------------------------
def mfi_heights(params: dict, n_rows: int = 7):
    """Heights [m] of the 7 cell rows (14 wall cells): from 25 mm above the hopper's top
    to 100 mm below the silo rim, equally spaced (our reading of the seed's Fig. 13)."""
    hh = 0.5 * (params["silo_diameter_m"] - params["outlet_diameter_m"]) * math.tan(math.radians(params["hopper_angle_deg"]))
    return np.linspace(hh + 0.025, params["silo_height_m"] - 0.1, n_rows)


def _phases(attrs) -> dict:
    ph = attrs["phases"]
    return {p["name"]: p for p in (json.loads(ph) if isinstance(ph, str) else ph)}


def _sector_deg(params) -> float:
    """The run's sector [deg]; run files made before the sector existed are the whole silo."""
    return float(params.get("sector_deg", _DEFAULTS.sector_deg))


def _has_rings(rec) -> bool:
    return "ring_edges" in rec.fields and "wall_ring_normal_force" in rec.time_series


def _geometry(p) -> tuple:
    return (float(p["silo_diameter_m"]), float(p["outlet_diameter_m"]), float(p["hopper_angle_deg"]))


def _measure(rec) -> dict:
    """Everything :func:`analyze_run` and :func:`curves` take from one run record.  Runs
    with the ring field (``wall_ring_normal_force``) give band pressures summed from the
    rings over any layout; older runs only the recorded bands."""
    p, a, f = rec.params, rec.attrs, rec.fields
    t_open = float(a["outlet_open_time_s"])
    t = rec.time
    pressure = rec.series("wall_pressure")
    st = _phases(a)["static"]
    edges = f["band_edges"].data
    out = dict(t_open=t_open, t=t, pressure=pressure, edges=edges, static=(st["t_start_s"], st["t_end_s"]))
    if _has_rings(rec):
        re_ = f["ring_edges"].data
        sh = ring_band_shares(re_, edges, *_geometry(p))
        fn = rec.series("wall_ring_normal_force")
        pressure = band_pressure_from_rings(fn, f["ring_area"].data, sh)
        out.update(pressure=pressure, ring_edges=re_, ring_area=f["ring_area"].data, ring_t=t, ring_fn=fn,
                   ring_fs=rec.series("wall_ring_shear_force"))
        if "ring_sample_time" in f and len(f["ring_sample_time"].data) > 1:
            # the ring forces every few steps from the static phase on: the field's own time resolution
            out.update(ring_t=f["ring_sample_time"].data, ring_fn=f["ring_normal_force_samples"].data,
                       ring_fs=f["ring_shear_force_samples"].data)
    out["p_ns"] = static_pressure(t, pressure, *out["static"])
    out["p_nd"] = dynamic_max_pressure(t, pressure, t_open)
    tt, mm = discharge.cumulative_discharge(f["exit_time"].data, f["exit_mass"].data, t_open)
    heights = mfi_heights(p)
    ts, mfi, mfi_h, _, _ = mfi_time_series(f["slice_time"].data, f["slice_offset"].data,
                                           f["slice_pos"].data, f["slice_vel"].data,
                                           0.5 * p["silo_diameter_m"], heights)
    out.update(td=tt, md=mm, heights=heights, ts=ts, mfi=mfi, mfi_h=mfi_h)
    return out


def _band_gammas(rec, m, band_edges) -> dict:
    """γ readings over ``band_edges`` [m] for every smoothing window (rings needed for a
    layout other than the recorded one)."""
    t, t_open = m["t"], m["t_open"]
    if "ring_edges" in m:
        sh = ring_band_shares(m["ring_edges"], band_edges, *_geometry(rec.params))
        pb = band_pressure_from_rings(m["ring_fn"], m["ring_area"], sh)
        t = m["ring_t"]
    else:
        if not np.array_equal(np.asarray(band_edges), np.asarray(m["edges"])):
            return {}
        pb = m["pressure"]
    ps = static_pressure(t, pb, *m["static"])
    return {w: gamma_readings(ps, dynamic_max_pressure(t, pb, t_open, smooth_s=w), band_edges, w)
            for w in SMOOTHING_WINDOWS_S}


def _static_window_means(m) -> tuple:
    sel = (m["ring_t"] >= m["static"][0]) & (m["ring_t"] <= m["static"][1])
    return m["ring_fn"][sel].mean(axis=0), m["ring_fs"][sel].mean(axis=0)


def _rest_summary(rec) -> dict:
    """static_at_rest (the rest criterion held from the end of the settle through the
    static window), settle_time_s (end of the fill to the onset of the rest window) and
    the motion at the opening; None where an older run recorded no grain speeds."""
    a, p = rec.attrs, rec.params
    if "max_grain_speed" not in rec.time_series or "settle_reason" not in a:
        return dict(static_at_rest=None, settle_time_s=None, ke_per_grain_at_opening_J=None,
                    max_grain_speed_at_opening_m_s=None)
    t = rec.time
    st = _phases(a)["static"]
    n = float(a["n_clumps"])
    ke = rec.series("translational_kinetic_energy") / n
    vm = rec.series("max_grain_speed")
    w = RestWindow(p["rest_ke_per_grain_J"], p["rest_max_speed_m_s"], p["rest_hold_s"])
    sel = (t >= st["t_start_s"]) & (t <= st["t_end_s"])
    held = bool(a["static_at_rest_start"]) and bool(np.all([w.holds(k, v) for k, v in zip(ke[sel], vm[sel])]))
    i = int(np.searchsorted(t, t_open_of(a), side="right") - 1)
    return dict(static_at_rest=held, settle_time_s=float(a["settle_time_s"]) if a["static_at_rest_start"] else None,
                ke_per_grain_at_opening_J=float(ke[max(i, 0)]), max_grain_speed_at_opening_m_s=float(vm[max(i, 0)]))


def t_open_of(attrs) -> float:
    return float(attrs["outlet_open_time_s"])


def _static_theory_of(rec, m, band_edges):
    p, a, f = rec.params, rec.attrs, rec.fields
    fn, fs = _static_window_means(m)
    mass = f["initial_mass"].data if "initial_mass" in f else np.full(len(f["initial_positions"].data),
                                                                      float(a["clump_mass_kg"]))
    heap = float(a.get("settled_heap_angle_deg", 0.0))
    # a symmetry sector: its forces, areas and masses as the whole silo's (pressures unchanged)
    sf = _sector_deg(p) / 360.0
    return static_theory(ring_edges=m["ring_edges"], ring_area=m["ring_area"] / sf, ring_normal_force=fn / sf,
                         ring_shear_force=fs / sf, positions=f["initial_positions"].data, masses=mass / sf,
                         band_edges=band_edges, diameter=p["silo_diameter_m"], outlet_diameter=p["outlet_diameter_m"],
                         hopper_angle_deg=p["hopper_angle_deg"],
                         grain_size=max(p["grain_length_m"], p["grain_width_m"]) * p["coarse_grain_factor"],
                         wall_friction=p["friction_wall"], grain_friction=p["friction_grain"],
                         heap_angle_deg=heap if math.isfinite(heap) else 0.0)


def _tube_left(rec) -> float | None:
    p, f = rec.params, rec.fields
    if not p["tube"] or "tube_index_at_opening" not in f:
        return None
    return tube_contents_left_fraction(f["initial_positions"].data, f["tube_index_at_opening"].data,
                                       f["final_positions"].data, f["final_index"].data, 0.5 * p["tube_diameter_m"],
                                       p["tube_outlet_clearance_m"], p["silo_height_m"])


def _developed_rate(td, md, startup_s: float = MFI_STARTUP_S) -> float:
    """Mean discharge rate [kg/s] after the start-up (exits after ``startup_s``), from the
    simulated outflow; NaN when too little left."""
    td, md = np.asarray(td, float), np.asarray(md, float)
    sel = td >= startup_s
    if sel.sum() < 5 or td[sel][-1] - td[sel][0] <= 0:
        return float("nan")
    return float(np.polyfit(td[sel], md[sel], 1)[0])


def _r(x, digits=5):
    v = P.finite_number(x)
    return None if v is None else float(f"{v:.{digits}g}")


def _rl(a, digits=5):
    return [_r(v, digits) for v in np.asarray(a, float).ravel()]


def analyze_run(rec) -> dict:
    """The numbers of one run record, as one flat dict (headline keys of
    :data:`HEADLINES` included).  A run of a symmetry sector (``sector_deg`` < 360)
    reports masses and flow rates for the whole silo (its own divided by
    sector_deg / 360); times, pressures and the MFI are its own."""
    p, a, f = rec.params, rec.attrs, rec.fields
    m = _measure(rec)
    t_open, t = m["t_open"], m["t"]
    sector_deg = _sector_deg(p)
    whole = 360.0 / sector_deg
    op = overpressure_coefficient(m["p_ns"], m["p_nd"])
    dt_ = discharge_time(m["td"], m["md"], float(a["bed_mass_kg"]))
    use = (m["ts"] >= t_open + MFI_STARTUP_S) & np.isfinite(m["mfi"])
    mfi_mean = float(np.mean(m["mfi"][use])) if use.any() else float("nan")
    edges = m["edges"]
    s_cg = float(p["coarse_grain_factor"])
    d_eq = equivalent_diameter(float(a["clump_mass_kg"]) / p["density_kg_m3"])
    T_s1 = beverloo_time_to_grain_size(dt_.time_s, p["outlet_diameter_m"], d_eq, d_eq / s_cg, k=BEVERLOO_K) \
        if math.isfinite(dt_.time_s) else float("nan")
    exits = f["exit_time"].data
    recorded = float(t[-1] - t_open)
    pause = longest_outflow_pause(exits, t_open, float(t[-1]))
    # eq. 9 read four ways over the paper's bands, at every smoothing window; the reported
    # γ of each reading is at the 0.05 s window (the seed's curves are sampled ~0.05 s apart)
    gam = _band_gammas(rec, m, edges)
    g05 = gam.get(0.05)
    trans_edges = np.array([float(v) for v in TRANSITION_BAND_EDGES_MM.split(",")]) * 1e-3
    gam_tr = _band_gammas(rec, m, trans_edges) if "ring_edges" in m else {}
    out = dict(
        tube=bool(p["tube"]), level=rec.settings.get("level"), state_id=rec.state_id, seed=int(p["seed"]),
        physics_id=physics_id(p),
        coarse_grain_factor=p["coarse_grain_factor"], n_clumps=int(a["n_clumps"]),
        sector_deg=sector_deg,
        discharge_time_s=dt_.time_s, discharge_time_extrapolated=dt_.extrapolated,
        discharge_fraction=dt_.fraction, flow_rate_kg_per_s=whole * dt_.flow_rate_kg_per_s,
        clump_equivalent_diameter_m=d_eq, discharge_time_beverloo_seed_grains_s=T_s1,
        # the per-band values from the ring field's samples when there are any (the same data as
        # the γ readings below), else from the recorded bands
        overpressure_coefficient=op.gamma,
        gamma_per_band=(g05.gamma_per_band if g05 else op.gamma_per_band).tolist(),
        band_of_max_static=g05.band_of_static_max if g05 else op.band_of_max_static,
        band_of_max_gamma=op.band_of_max_gamma,
        max_static_wall_pressure_Pa=float((g05.p_ns if g05 else m["p_ns"]).max()),
        static_pressure_Pa=(g05.p_ns if g05 else m["p_ns"]).tolist(),
        dynamic_max_pressure_Pa=(g05.p_nd if g05 else m["p_nd"]).tolist(),
        band_edges_m=_rl(edges), band_centres_m=(0.5 * (edges[:-1] + edges[1:])).tolist(),
        gamma_at_static_max_band=g05.gamma_at_static_max_band if g05 else None,
        gamma_at_80mm=g05.gamma_at_80mm if g05 else None,
        gamma_max_over_max=g05.gamma_max_over_max if g05 else op.gamma,
        band_at_80mm=g05.band_at_80mm if g05 else None,
        gamma_smoothing={f"{w:g}": dict(gamma_at_static_max_band=_r(g.gamma_at_static_max_band),
                                        gamma_at_80mm=_r(g.gamma_at_80mm), gamma_max_over_max=_r(g.gamma_max_over_max),
                                        gamma_per_band=_rl(g.gamma_per_band)) for w, g in gam.items()},
        transition_band_edges_m=_rl(trans_edges) if gam_tr else None,
        transition_bands=dict(p_ns_Pa=_rl(gam_tr[0.05].p_ns), p_nd_Pa=_rl(gam_tr[0.05].p_nd),
                              gamma_per_band=_rl(gam_tr[0.05].gamma_per_band),
                              band_of_static_max=gam_tr[0.05].band_of_static_max) if gam_tr else None,
        mfi_mean=mfi_mean, flow_regime=flow_regime(mfi_mean) if math.isfinite(mfi_mean) else "undetermined",
        bed_mass_kg=whole * float(a["bed_mass_kg"]), discharged_mass_kg=whole * float(m["md"][-1]),
        recorded_discharge_s=recorded, blocked=bool(a["blocked"]),
        discharged_clumps=int(len(exits)),
        longest_outflow_pause_s=pause, outlet_state=outlet_state(pause, recorded),
        settled_heap_angle_deg=float(a["settled_heap_angle_deg"]),
        fill_mode=str(a.get("fill_mode", p.get("fill_mode", "lattice"))),
        tubular_filling=bool(a.get("tubular_filling", False)),
        pour_rate_achieved_kg_s=float(a.get("pour_rate_achieved_kg_s", float("nan"))),
        fill_time_s=float(a["pour_last_batch_s"] - a["pour_start_s"]) if "pour_last_batch_s" in a else float("nan"),
        fill_complete=bool(a.get("fill_complete", True)),
        cpu_time_s=float(a["cpu_time_s"]), particle_steps=int(a["particle_steps"]),
        particle_steps_per_s=float(a["particle_steps_per_s"]), n_steps=int(a["n_steps"]),
        timestep_s=float(a["timestep_s"]),
        discharge_rate_developed_kg_s=whole * _developed_rate(m["td"], m["md"]),
        discharge_end_reason=str(a.get("end_reason", "")),
        tube_bore_over_grain=float(p["tube_diameter_m"]) / (max(p["grain_length_m"], p["grain_width_m"]) * s_cg),
        tube_hole_over_grain=float(p["tube_hole_size_m"]) / (max(p["grain_length_m"], p["grain_width_m"]) * s_cg),
        tube_contents_left_fraction=_tube_left(rec),
        tube_contents_at_opening=int(a["tube_contents_at_opening"]) if "tube_contents_at_opening" in a else None,
        timestep_safety=float(p.get("timestep_safety", 0.5)), timestep_fraction=float(p["timestep_fraction"]),
    )
    out["tube_passable"] = bool(out["tube_bore_over_grain"] >= 0.98 * PAPER_TUBE_BORE_OVER_GRAIN
                                and out["tube_hole_over_grain"] >= 0.98 * PAPER_TUBE_HOLE_OVER_GRAIN)
    out.update(_rest_summary(rec))
    th = _static_theory_of(rec, m, edges) if "ring_edges" in m and _bed_reaches_cylinder(rec) else None
    if th is not None:
        out.update(janssen_ratio_per_band=_rl(th.ratio["janssen_K_EN"]),
                   theory_ratio_per_band={k: _rl(v) for k, v in th.ratio.items()},
                   theory_pressure_per_band_Pa={k: _rl(v) for k, v in th.theory.items()},
                   static_position_janssen_to_hydrostatic=_rl(th.position),
                   k_wall_per_band=_rl(th.k_wall), wall_friction_mobilised_per_band=_rl(th.mu_mobilised),
                   static_theory_inputs={k: dict(v, value=_r(v["value"]) if not isinstance(v["value"], str)
                                                 else v["value"]) for k, v in th.inputs.items()},
                   static_maximum_height_m=static_maximum_height(m["ring_edges"],
                                                                 _static_window_means(m)[0] / m["ring_area"]),
                   wall_pair_friction_tan=list(a.get("wall_pair_friction_tan", [])),
                   wall_contacts_sliding_fraction=_r(a.get("wall_contacts_sliding_fraction")))
        rho_b = th.inputs["bulk_density_kg_m3"]["value"]
        ts, mfi = m["ts"], m["mfi"]
        t_f = funnel_onset(ts, mfi, t_open)
        if math.isfinite(t_f):
            m_at = float(np.interp(t_f - t_open, m["td"], m["md"])) if len(m["td"]) else 0.0
            out["funnel_onset_bed_height_m"] = bed_height_after(m_at, float(a["bed_mass_kg"]), rho_b,
                                                                *_geometry(p))
        else:
            out["funnel_onset_bed_height_m"] = None
        out["bed_height_at_end_m"] = bed_height_after(float(m["md"][-1]) if len(m["md"]) else 0.0,
                                                      float(a["bed_mass_kg"]), rho_b, *_geometry(p))
    else:   # no ring field, or a bed (smoke) that does not fill the cylinder: no silo theory applies
        out.update(janssen_ratio_per_band=None, funnel_onset_bed_height_m=None)
    return out


def _bed_reaches_cylinder(rec) -> bool:
    """The bed's top (98th percentile of the centres) lies high enough above the transition
    for a bulk-density window (:data:`DENSITY_WINDOW_MARGIN_GRAINS` grains each side) and a
    cylinder to compare with Janssen."""
    p = rec.params
    x = rec.fields["initial_positions"].data
    z = x[x[:, 2] > 0, 2]
    if not len(z):
        return False
    d = max(p["grain_length_m"], p["grain_width_m"]) * p["coarse_grain_factor"]
    hh = 0.5 * (p["silo_diameter_m"] - p["outlet_diameter_m"]) * math.tan(math.radians(p["hopper_angle_deg"]))
    return float(np.percentile(z, 98)) > hh + 2 * DENSITY_WINDOW_MARGIN_GRAINS * d + d


def physics_id(params: dict) -> str:
    """Hash of the physics parameters without the seed: the runs of one case that differ
    only by their random seed share it."""
    import hashlib
    d = {k: v for k, v in params.items() if k != "seed"}
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def curves(rec) -> dict:
    """The series of one run that the figures draw (times from the opening [s]): wall
    pressure per band ``t``, ``P`` [Pa]; discharged mass ``td``, ``md`` [kg] (whole
    silo); MFI ``ts``, ``mfi``, ``mfi_h`` (per cell row at ``heights`` [m]); the
    central-slice snapshots ``slice_offset``, ``slice_pos`` [m], ``slice_vel`` [m/s],
    ``slice_layer`` (initial layer of each clump); the outline ``silo`` (D, H, D_o [m],
    hopper angle [deg]) and ``tube`` (D_t, bottom clearance [m]) or None; ``ring_profile``
    (ring mid-heights ``z`` [m], static ring pressure ``p`` [Pa], ``theory`` {name: [Pa]}
    ring by ring, ``transition`` [m]) or None."""
    p, a, f = rec.params, rec.attrs, rec.fields
    m = _measure(rec)
    whole = 360.0 / _sector_deg(p)
    t_open = m["t_open"]
    profile = None
    if "ring_edges" in m and _bed_reaches_cylinder(rec):
        # every ring its own band: the static profile against the theory, ring by ring
        th = _static_theory_of(rec, m, m["ring_edges"])
        profile = dict(z=0.5 * (th.band_edges[:-1] + th.band_edges[1:]), p=th.p_dem, theory=th.theory,
                       transition=_DEFAULTS.hopper_height_m if p["silo_diameter_m"] == _DEFAULTS.silo_diameter_m
                       else 0.5 * (p["silo_diameter_m"] - p["outlet_diameter_m"])
                       * math.tan(math.radians(p["hopper_angle_deg"])))
    return dict(t=m["t"] - t_open, P=m["pressure"], td=m["td"], md=whole * m["md"], ts=m["ts"] - t_open,
                ring_profile=profile,
                mfi=m["mfi"], mfi_h=m["mfi_h"], heights=m["heights"],
                slice_offset=f["slice_offset"].data, slice_pos=f["slice_pos"].data,
                slice_vel=f["slice_vel"].data,
                slice_layer=np.floor(f["initial_positions"].data[f["slice_index"].data, 2]
                                     / float(a["layer_thickness_m"])).astype(int),
                silo=(p["silo_diameter_m"], p["silo_height_m"], p["outlet_diameter_m"], p["hopper_angle_deg"]),
                tube=(p["tube_diameter_m"], p["tube_outlet_clearance_m"]) if p["tube"] else None)


# ---------------------------------------------------------------------------------------------
# every case -> the summary
# ---------------------------------------------------------------------------------------------
def base_cases(cases: list) -> tuple:
    """(level, cases) that the summary reports: the runs of the finest level present
    (in the order of :data:`silolib.params.LEVELS`), and of those one case per tube
    setting — the finest grains (smallest coarse_grain_factor), the later one (in the
    order given) among equal factors — sorted without the tube first.  The runs of that
    case's physics that differ only by their seed are merged into it (:func:`merge_seeds`)."""
    if not cases:
        raise ValueError("cases: no soybean_silo case to summarize")
    rank = {lv: i for i, lv in enumerate(LEVELS)}
    level = max((c.get("level") or "smoke" for c in cases), key=lambda lv: rank.get(lv, -1))
    at_level = [c for c in cases if c.get("level") == level]
    chosen = {}
    for c in sorted(at_level, key=lambda c: -c["coarse_grain_factor"]):
        chosen[c["tube"]] = c
    out = []
    for k in sorted(chosen):
        pid = chosen[k].get("physics_id")
        group = [c for c in at_level if pid is not None and c.get("physics_id") == pid] or [chosen[k]]
        out.append(merge_seeds(group))
    return level, out


#: per-seed scalars whose mean the merged case holds and whose spread it reports
SEED_KEYS = ("discharge_time_s", "discharge_time_beverloo_seed_grains_s", "flow_rate_kg_per_s",
             "overpressure_coefficient", "gamma_at_static_max_band", "gamma_at_80mm", "gamma_max_over_max",
             "mfi_mean", "max_static_wall_pressure_Pa", "discharged_mass_kg", "discharge_rate_developed_kg_s",
             "tube_contents_left_fraction", "funnel_onset_bed_height_m", "settle_time_s", "static_maximum_height_m",
             "settled_heap_angle_deg")


def merge_seeds(group: list) -> dict:
    """One case from the runs of one physics that differ only by their seed: the first run's
    dict with, for :data:`SEED_KEYS`, the mean over the seeds (finite values), per-band
    lists averaged element by element, ``seeds`` (sorted), ``seed_state_ids``,
    ``seed_values`` {key: [per seed]} and ``seed_half_range`` {key: (max − min) / 2}."""
    if not group:
        raise ValueError("group: no run to merge")
    group = sorted(group, key=lambda c: c.get("seed", 0))
    out = dict(group[0])
    out["seeds"] = [c.get("seed") for c in group]
    out["seed_state_ids"] = [c.get("state_id") for c in group]
    vals, half = {}, {}
    for k in SEED_KEYS:
        v = [P.finite_number(c.get(k)) for c in group]
        vals[k] = v
        fin = [x for x in v if x is not None]
        if fin:
            out[k] = float(np.mean(fin))
            half[k] = 0.5 * (max(fin) - min(fin)) if len(fin) > 1 else None
    for k in ("gamma_per_band", "janssen_ratio_per_band", "static_pressure_Pa", "dynamic_max_pressure_Pa",
              "wall_friction_mobilised_per_band", "k_wall_per_band", "static_position_janssen_to_hydrostatic"):
        lists = [c.get(k) for c in group if isinstance(c.get(k), list)]
        if len(lists) > 1 and len({len(x) for x in lists}) == 1:
            arr = np.array([[np.nan if v is None else v for v in x] for x in lists], float)
            with np.errstate(invalid="ignore"):
                m = np.nanmean(arr, axis=0) if np.isfinite(arr).any() else arr[0]
            out[k] = [None if not math.isfinite(v) else float(v) for v in m]
    if len(group) > 1:   # a case is at rest only if every seed was
        flags = [c.get("static_at_rest") for c in group]
        out["static_at_rest"] = None if any(f is None for f in flags) else all(flags)
    out["seed_values"] = vals
    out["seed_half_range"] = half
    out["cpu_time_s"] = float(sum(c.get("cpu_time_s", 0.0) for c in group))        # the case's cost: all its seeds
    out["particle_steps"] = float(sum(c.get("particle_steps", 0.0) for c in group))
    return out


def _tube_name(tube: bool) -> str:
    return "with tube" if tube else "without tube"


def _key(tube: bool) -> str:
    return "tube" if tube else "no_tube"


def _seed_text(c: dict, key: str, fmt: str = "{:.3g}") -> str:
    """The mean and the per-seed values of ``key`` ("1.18 (seeds 1, 2: 1.16, 1.20)")."""
    v = c.get(key)
    if P.finite_number(v) is None:
        return "nan"
    seeds = c.get("seeds") or []
    per = (c.get("seed_values") or {}).get(key) or []
    text = fmt.format(v)
    if len(seeds) > 1 and len(per) == len(seeds):
        text += " (seeds " + ", ".join(str(x) for x in seeds) + ": " + \
                ", ".join("nan" if x is None else fmt.format(x) for x in per) + ")"
    return text


def _seed_verdict(row: dict, paper, c: dict, key: str) -> dict:
    """A value's verdict with the seed spread: with >= 2 seeds, reproduced when the mean
    lies within the paper's band widened by half the seeds' range (a difference inside
    the spread is not a difference)."""
    h = (c.get("seed_half_range") or {}).get(key)
    v = P.finite_number(c.get(key))
    if h is None or v is None or not isinstance(paper, P.PaperValue) or row["verdict"] != P.NOT_REPRODUCED:
        return row
    if abs(v - paper.value) <= paper.band + h:
        row = dict(row, verdict=P.REPRODUCED,
                   note="; ".join(x for x in (row.get("note", ""), f"within the band widened by half the seeds' "
                                              f"range ({h:.3g})") if x))
    return row


def _rest_text(c: dict) -> str:
    r = c.get("static_at_rest")
    if r is None:
        return "not recorded (run made before the rest criterion)"
    if r:
        return (f"at rest: the criterion held {c.get('settle_time_s', float('nan')):.2f} s after the fill and "
                f"through the static window (at the opening {c.get('ke_per_grain_at_opening_J', float('nan')):.2g} J "
                f"per clump, fastest {c.get('max_grain_speed_at_opening_m_s', float('nan')):.2g} m/s)")
    return (f"NOT at rest at the opening ({c.get('ke_per_grain_at_opening_J', float('nan')):.2g} J per clump, "
            f"fastest {c.get('max_grain_speed_at_opening_m_s', float('nan')):.2g} m/s): the settle ended on its "
            "longest duration")


def _list_text(values, edges_mm=None, fmt="{:.2f}") -> str:
    vals = ["—" if v is None or P.finite_number(v) is None else fmt.format(v) for v in values]
    if edges_mm is None:
        return ", ".join(vals)
    return ", ".join(f"{a:g}-{b:g}: {v}" for a, b, v in zip(edges_mm[:-1], edges_mm[1:], vals))


def case_rows(c: dict) -> list:
    """Report rows of one case (one tube setting)."""
    tube = c["tube"]
    name, k = _tube_name(tube), _key(tube)
    T_paper = PAPER[f"discharge_time_{k}_s"]
    state = c.get("outlet_state", "flowing")
    flowing = state == "flowing"
    edges_mm = [round(1e3 * e, 1) for e in c["band_edges_m"]] if c.get("band_edges_m") else None
    rows = [P.row(f"outlet flow during the recorded discharge, {name}", PAPER["outlet_flows"], None,
                  headline=f"outlet_flow_{k}", holds=flowing,
                  ours_text=f"{state}: {c['discharged_clumps']} clumps out, outflow paused up to "
                            f"{c['longest_outflow_pause_s']:.2f} of {c['recorded_discharge_s']:.2f} s")]
    discharge_rows = []
    T = c["discharge_time_s"]
    sim = P.finite_number(c.get("discharged_mass_kg"))
    sim_note = (f"{sim:.2f} kg of {c['bed_mass_kg']:.1f} kg simulated, the rest at the rate after the start-up"
                if sim is not None else "")
    discharge_rows.append(_seed_verdict(P.row(
        f"discharge time ({100 * c['discharge_fraction']:.0f} % out) [s], {name}"
        + (" (extrapolated)" if c["discharge_time_extrapolated"] else ""), T_paper, T,
        headline=f"discharge_time_{k}", ours_text=_seed_text(c, "discharge_time_s"),
        note="; ".join(x for x in (f"clumps x{c['coarse_grain_factor']:g} the seed's size" if
                                   c["coarse_grain_factor"] != _DEFAULTS.coarse_grain_factor else "",
                                   sim_note if c["discharge_time_extrapolated"] else "") if x)),
        T_paper, c, "discharge_time_s"))
    if c["coarse_grain_factor"] != _DEFAULTS.coarse_grain_factor:
        discharge_rows.append(_seed_verdict(P.row(
            f"discharge time [s], {name}, coarse clumps (x{c['coarse_grain_factor']:g}) "
            f"rescaled to the seed's grains by Beverloo (k = {BEVERLOO_K:g})", T_paper,
            c["discharge_time_beverloo_seed_grains_s"], headline=f"discharge_time_beverloo_{k}",
            ours_text=_seed_text(c, "discharge_time_beverloo_seed_grains_s"),
            note="Beverloo's k is itself uncertain (1.3-2.9 in the literature)"),
            T_paper, c, "discharge_time_beverloo_seed_grains_s"))
    g_paper = PAPER[f"gamma_{k}"]
    g = c.get("gamma_at_static_max_band")
    if g is None:   # a run made before the ring field: only max/max exists
        g = c["overpressure_coefficient"]
    discharge_rows.append(_seed_verdict(P.row(
        f"overpressure coefficient γ in the band of the static maximum (eq. 9 as the seed uses it), {name}",
        g_paper, g, headline=f"gamma_{k}", ours_text=_seed_text(c, "gamma_at_static_max_band")
        if c.get("gamma_at_static_max_band") is not None else None,
        note=f"band H{c['band_of_max_static'] + 1}; P_nd a 0.05 s running mean"), g_paper, c,
        "gamma_at_static_max_band"))
    if c.get("gamma_at_80mm") is not None:
        discharge_rows.append(_seed_verdict(P.row(
            f"overpressure coefficient γ in the band of H_z = 80 mm, {name}", g_paper, c["gamma_at_80mm"],
            headline=f"gamma_80mm_{k}", ours_text=_seed_text(c, "gamma_at_80mm"),
            note="the seed's band of the maximum and of the overpressure (Sec. 4.2, Fig. 20)"),
            g_paper, c, "gamma_at_80mm"))
    discharge_rows.append(P.row(
        f"overpressure coefficient γ as max P_nd / max P_ns over the bands (our earlier reading), {name}",
        g_paper, c.get("gamma_max_over_max", c["overpressure_coefficient"]), headline=f"gamma_max_over_max_{k}",
        note="a labelled variant: the two maxima may lie in different bands"))
    sm = c.get("gamma_smoothing") or {}
    if sm:
        discharge_rows.append(P.row(
            f"γ in the band of the static maximum against the smoothing of P_nd (raw, 0.01, 0.02, 0.05 s), {name}",
            None, None, headline=f"gamma_smoothing_{k}",
            ours_text=", ".join(f"{w} s: {v['gamma_at_static_max_band']}" for w, v in sm.items()),
            note="raw = the ring force every few steps (ring_sample_time)"))
    regime = PAPER[f"regime_{k}"]
    expected = "funnel" if tube else "mass"
    mfi = c["mfi_mean"]
    mfi_text = f"{mfi:.3g}" if P.finite_number(mfi) is not None else "nan"
    discharge_rows.append(P.row(f"flow regime (mean MFI {mfi_text}), {name}", regime, None,
                                headline=f"flow_regime_{k}", ours_text=c["flow_regime"],
                                holds=None if c["flow_regime"] == "undetermined" else c["flow_regime"] == expected))
    if not tube and "funnel_onset_bed_height_m" in c:
        fo = c.get("funnel_onset_bed_height_m")
        discharge_rows.append(_seed_verdict(P.row(
            "bed height at the mass -> funnel change [m], without tube", PAPER["funnel_onset_bed_height_m"], fo,
            headline="funnel_onset_height_no_tube",
            ours_text=_seed_text(c, "funnel_onset_bed_height_m") if fo is not None else
            f"no change in the record (bed still {c.get('bed_height_at_end_m') or float('nan'):.3f} m at the end)",
            note="equivalent surface of the bed left when the MFI (0.2 s mean) first falls below 0.3"),
            PAPER["funnel_onset_bed_height_m"], c, "funnel_onset_bed_height_m"))
    if tube:
        left = c.get("tube_contents_left_fraction")
        discharge_rows.append(P.row(
            "the tube's contents flow out (share of the clumps inside the tube at the opening that left it)",
            PAPER["tube_contents_flow"], None, headline="tube_contents_left",
            ours_text=_seed_text(c, "tube_contents_left_fraction") if left is not None else "not recorded",
            holds=None if left is None else left >= TUBE_CONTENTS_LEFT_MIN,
            note=f"{c.get('tube_contents_at_opening')} clumps in the tube at the opening"))
    if not flowing:    # discharge numbers of a clogged outlet are no reproduction
        for r in discharge_rows:
            r["note"] = "; ".join(x for x in (r["note"], f"the outlet was {state}: not a discharge value") if x)
            if r["verdict"] == P.REPRODUCED:
                r["verdict"] = P.NOT_REPRODUCED
                r["verdict_if_flowing"] = P.REPRODUCED
    rows += discharge_rows
    bc = c["band_centres_m"][c["band_of_max_static"]]
    rows.append(P.row(f"height of the band of max. static pressure [m], {name}",
                      PAPER["max_static_band_height_m"], bc, headline=f"max_static_band_{k}",
                      note=f"band H{c['band_of_max_static'] + 1} of the bands {_list_text(edges_mm, None, '{:g}')} mm"
                      if edges_mm else f"band H{c['band_of_max_static'] + 1}"))
    zmax = c.get("static_maximum_height_m")
    if zmax is not None:
        hh = _DEFAULTS.hopper_height_m
        rows.append(P.row(f"height of the static maximum on the ring field [m], {name}", PAPER["static_max_at_cone_top"],
                          None, headline=f"static_max_height_{k}", ours_text=_seed_text(c, "static_maximum_height_m"),
                          holds=abs(zmax - hh) <= STATIC_MAX_NEAR_TRANSITION_M,
                          note=f"the transition is at {hh:.3f} m"))
    rows.append(P.row(f"static state before the opening, {name}", None, None, headline=f"static_at_rest_{k}",
                      ours_text=_rest_text(c)))
    jr = c.get("janssen_ratio_per_band")
    if jr:
        inp = c.get("static_theory_inputs") or {}

        def iv(name_, fmt="{:.3g}"):
            v = (inp.get(name_) or {}).get("value")
            return fmt.format(v) if P.finite_number(v) is not None else str(v)
        rows.append(P.row(
            f"static wall pressure / silo theory per band (cylinder: Janssen; cone: EN 1991-4 hopper), {name}",
            None, None, headline=f"janssen_ratio_{k}", ours_text=_list_text(jr, edges_mm),
            note=f"K = {iv('K_EN')} (1.1(1 - sin 25 deg), EN Table E.1 soybeans), mu_w = {iv('wall_friction')}, "
                 f"rho_b = {iv('bulk_density_kg_m3', '{:.0f}')} kg/m^3 and surface {iv('equivalent_surface_m')} m "
                 f"(measured), z_o = {iv('janssen_depth_K_EN_m')} m, h_c/d_c = {iv('slenderness_hc_over_dc')} "
                 "(EN: intermediate); other K and EN's intermediate form: theory_ratio_per_band"))
        pos = c.get("static_position_janssen_to_hydrostatic") or []
        mu = c.get("wall_friction_mobilised_per_band") or []
        kw = c.get("k_wall_per_band") or []
        rows.append(P.row(
            f"where the static state sits: (p - p_Janssen) / (K gamma z - p_Janssen) per cylinder band, {name}",
            None, None, headline=f"janssen_position_{k}", ours_text=_list_text(pos, edges_mm),
            note="0 = Janssen (wall friction fully mobilised), 1 = K gamma z (no wall friction)"))
        rows.append(P.row(
            f"wall friction mobilised tau_w / p_w per band (mu_w = {iv('wall_friction')}) and K = p_w / sigma_v, {name}",
            None, None, headline=f"wall_friction_mobilised_{k}",
            ours_text="tau/p: " + _list_text(mu, edges_mm, "{:.3f}") + "; K: " + _list_text(kw, edges_mm),
            note="from the rings' static normal and down-slope shear forces and the force balance of the grains "
                 f"above; wall pairs' tan(phi) in YADE: {c.get('wall_pair_friction_tan')}"))
    rows.append(P.row(f"settled heap angle [deg], {name} ({c['fill_mode']} fill)", PAPER["heap_of_repose"],
                      None, headline=f"heap_angle_{k}", ours_text=f"{c['settled_heap_angle_deg']:.1f} deg",
                      holds=c["settled_heap_angle_deg"] >= HEAP_MIN_DEG))
    rows.append(P.row(f"max. static wall pressure [Pa], {name}", None, c["max_static_wall_pressure_Pa"],
                      headline=f"max_static_pressure_{k}", note="seed Figs. 18-19 show it, not tabulated"))
    if tube and "tube_bore_over_grain" in c:
        rows.append(P.row("tube bore and holes in grain sizes (the seed's tube: 7.1 and 3.6)", None, None,
                          headline="tube_passable",
                          ours_text=f"bore {c['tube_bore_over_grain']:.2f}, holes {c['tube_hole_over_grain']:.2f}: "
                                    + ("passable as the seed's" if c.get("tube_passable") else "NOT passable")))
    return rows


#: the tube's headlines, which need a tube the grains can pass
TUBE_HEADLINES = ("gamma_tube", "gamma_80mm_tube", "gamma_max_over_max_tube", "flow_regime_tube",
                  "discharge_time_tube", "discharge_time_beverloo_tube", "discharge_time_ratio",
                  "tube_contents_left", "static_max_height_tube", "max_static_band_tube")
#: headlines that need the static state at rest (P_ns, its maximum, the static profile)
STATIC_HEADLINES = ("gamma_{k}", "gamma_80mm_{k}", "gamma_max_over_max_{k}", "max_static_band_{k}",
                    "static_max_height_{k}")
#: headlines the quick level's 0.6 s of discharge cannot resolve
QUICK_DISCHARGE_HEADLINES = ("discharge_time_no_tube", "discharge_time_beverloo_no_tube", "flow_regime_no_tube",
                             "funnel_onset_height_no_tube")


def unresolved_reasons(level: str, cases: list) -> dict:
    """{headline: why} of the headlines this level cannot resolve: the tube's when the
    tube is not passable (or was not run at this level), and at the quick level the
    developed discharge."""
    why = {}
    tubes = [c for c in cases if c["tube"]]
    params = None
    try:
        from silolib.params import params_for_level
        params = params_for_level("soybean_silo", level, {"tube": "True"})
    except ValueError:
        params = None
    bore = params.tube_bore_over_grain if params else float("nan")
    hole = params.tube_hole_over_grain if params else float("nan")
    passable = params.tube_passable() if params else False
    if tubes and "tube_bore_over_grain" in tubes[0]:   # the run's own tube (a study row may differ)
        bore, hole = tubes[0]["tube_bore_over_grain"], tubes[0]["tube_hole_over_grain"]
        passable = bool(tubes[0].get("tube_passable"))
    if not passable:
        s = params.coarse_grain_factor if params else float("nan")
        text = (f"tube not passable at x{s:g}: bore {bore:.1f} grain sizes, holes {hole:.1f} (the seed's 7.1 and "
                "3.6): its contents cannot leave and the funnel flow cannot form; see the reference level")
        for h in TUBE_HEADLINES:
            why[h] = text
    if level == "quick":
        for h in QUICK_DISCHARGE_HEADLINES:
            why[h] = ("0.6 s of discharge (about 0.4 kg of 13.7): no developed discharge and no mass -> funnel change "
                      "(at about 2.6 kg out); see the reference level")
    for c in cases:   # a static state that was not at rest: its static headlines are not the seed's static state
        if c.get("static_at_rest") is False:
            ke, vm = c.get("ke_per_grain_at_opening_J"), c.get("max_grain_speed_at_opening_m_s")
            text = (f"the bed was not at rest at the opening ({ke:.2g} J per clump, fastest {vm:.2g} m/s): at "
                    f"timestep_safety {c.get('timestep_safety', 0.5):g} the adaptive step heats the clumps at the "
                    "bottom (at half of it they come to rest, docs); see the reference level") \
                if P.finite_number(ke) is not None and P.finite_number(vm) is not None else \
                "the bed was not at rest at the opening; see the reference level"
            for h in STATIC_HEADLINES:
                why.setdefault(h.format(k=_key(c["tube"])), text)
    return why


def resolve_at_level(rows: list, level: str, cases: list) -> list:
    """Mark the rows whose headline this level cannot resolve (:func:`unresolved_reasons`)."""
    why = unresolved_reasons(level, cases)
    out = []
    for r in rows:
        h = r.get("headline")
        if h in why and r["verdict"] not in (P.NO_PAPER_VALUE, P.NOT_RESOLVED):
            r = dict(r, verdict_if_resolved=r["verdict"], verdict=P.NOT_RESOLVED, not_resolved_why=why[h])
        out.append(r)
    return out


def missing_case_rows(tube: bool, why: str | None = None) -> list:
    """Rows of a tube setting that was not run (its paper values, ours 'not run', or not
    resolved at this level with ``why``)."""
    name, k = _tube_name(tube), _key(tube)
    kw = dict(resolved=False, not_resolved_why=why) if why else {}
    return [P.row(f"discharge time [s], {name}", PAPER[f"discharge_time_{k}_s"], None,
                  headline=f"discharge_time_{k}", ours_text="not run", **kw),
            P.row(f"overpressure coefficient γ, {name}", PAPER[f"gamma_{k}"], None,
                  headline=f"gamma_{k}", ours_text="not run", **kw),
            P.row(f"flow regime, {name}", PAPER[f"regime_{k}"], None, headline=f"flow_regime_{k}",
                  ours_text="not run", **kw)]


def report_rows(cases: list, level: str | None = None) -> list:
    """Paper value vs ours for every headline of the base cases (:func:`base_cases`); rows
    this level cannot resolve say so (:func:`resolve_at_level`)."""
    rows = []
    by = {c["tube"]: c for c in cases}
    why = unresolved_reasons(level, cases) if level else {}
    for tube in (False, True):
        if tube in by:
            rows += case_rows(by[tube])
        else:
            rows += missing_case_rows(tube, why.get(f"gamma_{_key(tube)}"))
    if False in by and True in by and all(math.isfinite(by[k]["discharge_time_s"]) for k in by):
        ratio = by[True]["discharge_time_s"] / by[False]["discharge_time_s"]
        seed_ratio = PAPER["discharge_time_tube_s"].value / PAPER["discharge_time_no_tube_s"].value
        spread = max([0.0] + [((by[k].get("seed_half_range") or {}).get("discharge_time_s") or 0.0)
                              / by[k]["discharge_time_s"] for k in by])
        bound = 1 + max(2 * DISCHARGE_TIME_SEED_SPREAD, 2 * spread)
        rows.append(P.row("discharge time ratio tube / no tube", PAPER["tube_slows_discharge"], None,
                          headline="discharge_time_ratio", ours_text=f"{ratio:.3g}",
                          holds=ratio > bound,
                          note=f"the seed's frames give {seed_ratio:.3g}; must exceed {bound:.3g}"
                               + (f" (this level's seeds spread T95 by ±{100 * spread:.1f} %)" if spread else "")))
    return resolve_at_level(rows, level, cases) if level else rows


def summarize(cases: list) -> Summary:
    """The summary of every case: ``numbers`` = the base cases (:func:`base_cases`, seeds
    merged), the level they are of and their throughput (clumps and member spheres);
    ``report`` = the rows of :func:`report_rows`."""
    level, chosen = base_cases(cases)
    cpu = float(sum(c["cpu_time_s"] for c in chosen))
    steps = float(sum(c["particle_steps"] for c in chosen))
    rate = steps / cpu if cpu > 0 else 0.0
    numbers = dict(cases=chosen, analysed_level=level, particle_steps_per_s=rate, clump_steps_per_s=rate,
                   sphere_steps_per_s=CLUMP_MEMBERS * rate,
                   particle_note=f"particles are clumps ({CLUMP_MEMBERS} spheres each); "
                                 "particle_steps_per_s counts clump-steps",
                   unresolved_at_this_level=unresolved_reasons(level, chosen))
    return Summary(numbers=numbers, report=report_rows(chosen, level))


# ---------------------------------------------------------------------------------------------
# studies (their own tables, run on demand; their summaries kept in docs/studies/)
# ---------------------------------------------------------------------------------------------
#: the headlines the half-step study compares (scalar keys of a case)
HALFSTEP_KEYS = ("gamma_at_static_max_band", "gamma_at_80mm", "gamma_max_over_max", "max_static_wall_pressure_Pa",
                 "static_maximum_height_m", "discharge_rate_developed_kg_s", "discharge_time_s", "mfi_mean",
                 "funnel_onset_bed_height_m", "tube_contents_left_fraction", "settle_time_s")
HALFSTEP_TOLERANCE = 0.05     # the bar: a headline at half the step within 5 %
STEP_FIELDS = ("timestep_fraction", "timestep_safety")


def _step_free_id(rec) -> str:
    return physics_id({k: v for k, v in rec.params.items() if k not in STEP_FIELDS})


def build_halfstep(runs) -> dict:
    """The half-step study from its runs: pairs of runs of one physics at the chosen step
    and at half of it (``timestep_fraction`` and ``timestep_safety`` halved); per pair and
    headline the relative change (f/2 − f) / |f| and whether it is within
    :data:`HALFSTEP_TOLERANCE`."""
    groups = {}
    for r in runs:
        groups.setdefault(_step_free_id(r), []).append(r)
    pairs = []
    for recs in groups.values():
        recs = sorted(recs, key=lambda r: -float(r.params["timestep_fraction"]))
        if len(recs) < 2:
            continue
        full, half = analyze_run(recs[0]), analyze_run(recs[-1])
        changes = {}
        for k in HALFSTEP_KEYS:
            a, b = P.finite_number(full.get(k)), P.finite_number(half.get(k))
            changes[k] = None if a is None or b is None or a == 0 else (b - a) / abs(a)
        pairs.append(dict(tube=full["tube"], seed=full["seed"], state_ids=[full["state_id"], half["state_id"]],
                          timestep_fraction=[recs[0].params["timestep_fraction"], recs[-1].params["timestep_fraction"]],
                          relative_change=changes,
                          within_tolerance={k: (None if v is None else abs(v) <= HALFSTEP_TOLERANCE)
                                            for k, v in changes.items()},
                          cpu_time_s=[full["cpu_time_s"], half["cpu_time_s"]]))
    if not pairs:
        raise ValueError("runs: no pair of runs at a step and at half of it in the half-step study")
    return dict(study="halfstep", pairs=pairs, tolerance=HALFSTEP_TOLERANCE,
                cpu_time_s=float(sum(sum(p_["cpu_time_s"]) for p_ in pairs)))


def halfstep_report_rows(study: dict) -> list:
    rows = []
    for pr in study["pairs"]:
        name = _tube_name(pr["tube"])
        bad = [k for k, v in pr["within_tolerance"].items() if v is False]
        text = ", ".join(f"{k} {100 * v:+.1f} %" for k, v in pr["relative_change"].items() if v is not None)
        rows.append(P.row(f"half the time step: headline changes, {name} (seed {pr['seed']})", None, None,
                          headline=f"halfstep_{_key(pr['tube'])}", ours_text=text,
                          note=(f"outside ±{100 * study['tolerance']:g} %: {', '.join(bad)}" if bad else
                                f"all within ±{100 * study['tolerance']:g} %") + f" ({study.get('source', '?')})"))
    return rows


TUBE_STUDY_KEYS = ("tube_bore_over_grain", "tube_hole_over_grain", "tube_passable", "tubular_filling",
                   "coarse_grain_factor", "tube_contents_at_opening", "tube_contents_left_fraction",
                   "gamma_at_static_max_band", "gamma_at_80mm", "mfi_mean", "flow_regime",
                   "discharge_rate_developed_kg_s", "discharged_mass_kg", "max_static_wall_pressure_Pa",
                   "static_maximum_height_m", "cpu_time_s")


def build_tube(runs) -> dict:
    """The tube study from its runs: the tube's headlines per row (tube scaled with the
    grains or not, filled through it or poured over it, grain size)."""
    cases = [analyze_run(r) for r in runs]
    rows = [dict({k: c.get(k) for k in TUBE_STUDY_KEYS}, state_id=c["state_id"], seed=c["seed"],
                 tube=c["tube"]) for c in cases if c["tube"]]
    if not rows:
        raise ValueError("runs: no run with the tube in the tube study")
    return dict(study="tube", runs=rows, cpu_time_s=float(sum(c["cpu_time_s"] for c in cases)))


def tube_study_key(r: dict) -> str:
    """The report key of a tube-study row, from its physics: grain scale, bore in grain
    sizes, filled through the tube or poured over it (stable while the table's other
    columns change)."""
    how = "filled" if r["tubular_filling"] else "poured"
    return f"tube_study_x{r['coarse_grain_factor']:g}_bore{r['tube_bore_over_grain']:.1f}d_{how}"


def tube_report_rows(study: dict) -> list:
    rows = []
    for r in study["runs"]:
        left = r.get("tube_contents_left_fraction")
        rows.append(P.row(
            f"tube study: x{r['coarse_grain_factor']:g} grains, bore {r['tube_bore_over_grain']:.1f} d, holes "
            f"{r['tube_hole_over_grain']:.1f} d, {'filled through the tube' if r['tubular_filling'] else 'poured over it'}",
            PAPER["tube_contents_flow"], None, headline=tube_study_key(r),
            ours_text=f"contents left: {left if left is None else round(left, 3)}; regime {r.get('flow_regime')}; "
                      f"γ {r.get('gamma_at_static_max_band')}",
            holds=None if left is None else left >= TUBE_CONTENTS_LEFT_MIN,
            note=study.get("source", "")))
    return rows


STUDIES = {
    "halfstep": Study(
        title="soybean_silo: every headline at the chosen time step and at half of it (reference physics)",
        required_keys=("pairs", "tolerance"), report_rows=halfstep_report_rows, build=build_halfstep),
    "tube": Study(
        title="soybean_silo: a tube the grains can pass (scaled with the grains or not, filled through it or "
              "poured over it)",
        required_keys=("runs",), report_rows=tube_report_rows, build=build_tube),
}
