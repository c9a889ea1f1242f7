"""silo_bottoms_2d (seed 002, Chuayjan et al.): discharge per outlet, bottom-segment
pressures, arches, dead zones, and the comparison with the seed's claims.

The scenario interface (:mod:`analysis.scenario`): :data:`PAPER` (every claim the report
compares with, its source in the seed and its criterion), :data:`HEADLINES`,
:func:`analyze_run` (one run -> one flat dict of numbers), :func:`summarize` (the cases
-> summary numbers and report rows) and :data:`STUDIES` (the arching study of
``yade_scripts/tables/silo_bottoms_2d.arches.table``).  Everything here is pure numpy on
arrays in SI units; the figures (``analysis.figures.silo_bottoms_2d``) recompute their
curves from the run records with :func:`run_arrays`.

Seed 002 states no number for a flow rate or a pressure, only orderings between the three
bottoms (Sec. 3, Figs. 3-9; Abstract; Sec. 4), so every comparison is a
:class:`analysis.paper.PaperClaim`.  An ordering is decided at a stated *resolution*: two
values whose difference is inside it are "equal", and "flat is highest" holds only when
the flat exceeds the next bottom by more than the resolution.
"""
from __future__ import annotations

import math

import numpy as np

from silolib.constants import GRAVITY
from silolib.params import params_for_level
from silolib.params.silo_bottoms_2d import (AREA_FRACTION_ESTIMATE, BOTTOMS, DOUBLE_READINGS, LEVELS,
                                            SiloBottoms2DParams)

from . import discharge, paper
from .scenario import Headline, Study, Summary

SCENARIO = "silo_bottoms_2d"
#: the bottoms in the order of every table and figure
BOTTOM_ORDER = BOTTOMS
#: displacement [in large-grain diameters] below which a grain counts as never moved
DEAD_ZONE_THRESHOLD_D = 1.0
#: grains that must remain over an outlet for a stop of its flow to count as an arch
#: (the scene, yade_scripts/silo_bottoms_2d.py, uses it for its "jammed" stop too)
ARCH_MIN_GRAINS = 3
#: the seed's time step [s] (seed 002, Table 1); a setting, shown beside ours in the report
SEED_TIMESTEP_S = 5.2711e-6
#: upper bound of the seed's mean discharge rate [grains/s]: its 7500-grain bed is still
#: flowing at t = 75 s (Figs. 6-7), so at most 7500 / 75 = 100 grains/s left on average
SEED_MAX_GRAINS_PER_S = 7500 / 75.0

# ---- resolutions of the comparisons (a difference inside one is "equal") ------------------------

# Each is the largest change of that quantity measured between two runs of the same
# physics that differ only in their packing (a new time step or a new lattice rounding
# makes a new realisation): docs/silo_bottoms_2d.md, "Realisation noise", where every
# pair is listed.

#: relative resolution of a flow-rate comparison: largest measured change 4.3 % (double,
#: seed step against 0.25 of the critical step, 1500 discs)
FLOW_RATE_RESOLUTION_REL = 0.05
#: relative resolution of the bottom-mean pressure at rest: largest measured change 10.5 %
#: (hopper, 0.4 against 0.25 of the critical step, quick level)
STATIC_PRESSURE_RESOLUTION_REL = 0.11
#: relative resolution of the bottom-mean pressure in the discharge window: largest measured
#: change 2.4 % (double, seed step against 0.25, quick level); 7 % keeps a margin of about 3x
#: over it, as only ten pairs were measured
PRESSURE_RESOLUTION_REL = 0.07
#: relative resolution of a single segment's mean (the largest one, or the one or two at an
#: outlet): largest measured change 23 % (flat largest segment, 1487 Pa at the seed step
#: against 1830 Pa at 0.25 of the critical step, speed-against-error sweep)
MAX_SEGMENT_RESOLUTION_REL = 0.25
#: absolute resolution of a dead-zone fraction: largest measured change 0.012 (flat, 0.085 at
#: 0.4 against 0.073 at 0.25 of the critical step, speed-against-error sweep)
DEAD_ZONE_RESOLUTION = 0.02


def _ordering_criterion(quantity: str, resolution_rel: float, why: str) -> str:
    return (f"{quantity}: the named bottom is the extreme of the three by a relative margin > "
            f"{100 * resolution_rel:.0f} % over the next one (a difference inside {100 * resolution_rel:.0f} % "
            f"is 'equal'; {why}, docs/silo_bottoms_2d.md 'Realisation noise')")


_STATIC_WHY = "largest change between two packings 10.5 %"
_PRESSURE_WHY = "largest change between two packings 2.4 %, about 3x kept as margin"
_SEGMENT_WHY = "largest change of a single segment's mean between two packings 23 %"

#: seed 002's claims the report compares with (source: figure, section of the seed)
PAPER = {
    "flat_fastest": paper.PaperClaim(
        text="the flow rate of particles in a flat-bottomed silo is the highest",
        source="seed 002, Sec. 3 (paragraph on Figs. 6-9)",
        criterion=_ordering_criterion("mean flow rate", FLOW_RATE_RESOLUTION_REL,
                                      "largest change between two packings 4.3 %")),
    "static_pressure_flat_highest": paper.PaperClaim(
        text="the maxima of the average normal wall pressure occurs in the flat-bottomed silo (at the opening, "
             "t = 0 of Fig. 9)",
        source="seed 002, Sec. 3 and Fig. 9; Sec. 4",
        criterion=_ordering_criterion("mean bottom pressure at rest", STATIC_PRESSURE_RESOLUTION_REL, _STATIC_WHY)),
    "static_pressure_double_lowest": paper.PaperClaim(
        text="the minima [of the average normal wall pressure] appears in the silo with double-opening bottom "
             "(at the opening, t = 0 of Fig. 9)",
        source="seed 002, Sec. 3 and Fig. 9; Sec. 4",
        criterion=_ordering_criterion("mean bottom pressure at rest", STATIC_PRESSURE_RESOLUTION_REL, _STATIC_WHY)),
    "mean_pressure_flat_highest": paper.PaperClaim(
        text="the maxima of the average normal wall pressure occurs in the flat-bottomed silo",
        source="seed 002, Sec. 3 and Fig. 9 (average along the bottom, first 70 s of discharge); Sec. 4",
        criterion=_ordering_criterion("mean bottom pressure, discharge window", PRESSURE_RESOLUTION_REL,
                                      _PRESSURE_WHY)),
    "mean_pressure_double_lowest": paper.PaperClaim(
        text="the minima [of the average normal wall pressure] appears in the silo with double-opening bottom",
        source="seed 002, Sec. 3 and Fig. 9 (average along the bottom, first 70 s of discharge); Sec. 4",
        criterion=_ordering_criterion("mean bottom pressure, discharge window", PRESSURE_RESOLUTION_REL,
                                      _PRESSURE_WHY)),
    "max_pressure_flat_highest": paper.PaperClaim(
        text="high pressure appear[s] in the flat-bottomed silo",
        source="seed 002, Abstract",
        criterion=_ordering_criterion("largest segment pressure", MAX_SEGMENT_RESOLUTION_REL, _SEGMENT_WHY)),
    "max_pressure_double_lowest": paper.PaperClaim(
        text="low pressure occur[s] in a double-opening bottom silo",
        source="seed 002, Abstract",
        criterion=_ordering_criterion("largest segment pressure", MAX_SEGMENT_RESOLUTION_REL, _SEGMENT_WHY)),
    "outlet_segments_highest": paper.PaperClaim(
        text="the high pressure occurs in the segments close to outlets",
        source="seed 002, Sec. 3, Figs. 3-5",
        criterion=(f"mean pressure of the segments touching an outlet / mean of all segments, discharge window, "
                   f"> 1 + {100 * MAX_SEGMENT_RESOLUTION_REL:.0f} % for every bottom (one or two segments are "
                   f"as noisy as the largest one: {_SEGMENT_WHY}, docs/silo_bottoms_2d.md 'Realisation noise')")),
    "arch_alternation": paper.PaperClaim(
        text="arching switches between the left and the right outlets (right outlet arched 4.7-13 s, "
             "left from 18 s, right again at 100 s)",
        source="seed 002, Sec. 3, Fig. 8",
        criterion="at least one alternation in a double-bottom discharge with the seed's outlets: an arch "
                  f"(no exit for the arch window with >= {ARCH_MIN_GRAINS} grains over the outlet) over one outlet "
                  "after the previous arch, over the other, broke"),
    "first_arch_s": paper.PaperRange(
        4.7, 13.0, "s", "seed 002, Sec. 3, Fig. 8",
        reason="the first arch (right outlet) formed at 4.7 s and broke at 13 s; a discharge that ends before "
               "4.7 s without emptying the bed cannot show the seed's arching"),
    "dead_zones_flat": paper.PaperClaim(
        text="dead zones gradually form around [the flat-bottomed silo's] corners",
        source="seed 002, Sec. 3 (paragraph on Figs. 6-9) and Fig. 6; Abstract",
        criterion=(f"the flat bottom has the largest dead-zone fraction (grains that moved less than one large "
                   f"diameter), by more than {DEAD_ZONE_RESOLUTION:g} (largest change of the flat's fraction "
                   f"between two packings 0.012, docs/silo_bottoms_2d.md 'Realisation noise')")),
}

#: the seed's arches in its double bottom (Sec. 3, Fig. 8: right 4.7 s, left 18 s, right 100 s)
SEED_ARCH_COUNT = 3
#: passages through its outlets during the seed's 100 s: at most SEED_MAX_GRAINS_PER_S x 100 s
SEED_MAX_PASSAGES = SEED_MAX_GRAINS_PER_S * 100.0
#: the seed's arching rate per passage is at least this (3 arches in at most 10 000 passages)
SEED_MIN_ARCH_RATE = SEED_ARCH_COUNT / SEED_MAX_PASSAGES
#: confidence of the Poisson bounds on an arching rate
ARCH_RATE_CONFIDENCE = 0.95

PAPER.update({
    "seed_time_scale": paper.PaperRange(
        0.0, SEED_MAX_GRAINS_PER_S, "grains/s", "seed 002, Sec. 3 and Figs. 6-7 (discharge still running at "
        "t = 75 s); Table 1 (7500 grains)",
        reason="an upper bound on the seed's mean rate: its 7500 grains had not all left after 75 s"),
    "flat_fastest_equal_mass": paper.PaperClaim(
        text="the flow rate of particles in a flat-bottomed silo is the highest",
        source="seed 002, Sec. 3 (paragraph on Figs. 6-9)",
        criterion="flow rate at equal discharged mass (slope of the discharge between f - 5 % and f + 5 % of the "
                  "bed, f = 10-40 %): the flat exceeds the other bottoms at every fraction reached by more than "
                  f"the seed spread (3 seeds: ranges do not overlap) or, with one run per bottom, by more than "
                  f"{100 * FLOW_RATE_RESOLUTION_REL:.0f} % (realisation noise); inside it they are 'equal'"),
    "pressure_flat_highest_equal_mass": paper.PaperClaim(
        text="the maxima of the average normal wall pressure occurs in the flat-bottomed silo",
        source="seed 002, Sec. 3 and Fig. 9; Sec. 4",
        criterion="mean bottom pressure at equal discharged mass (f = 10-40 %, +-5 %): the flat above the others by "
                  f"more than the seed spread, or by {100 * PRESSURE_RESOLUTION_REL:.0f} % with one run per bottom"),
    "pressure_double_lowest_equal_mass": paper.PaperClaim(
        text="the minima [of the average normal wall pressure] appears in the silo with double-opening bottom",
        source="seed 002, Sec. 3 and Fig. 9; Sec. 4",
        criterion="mean bottom pressure at equal discharged mass (f = 10-40 %, +-5 %): the double below the others "
                  f"by more than the seed spread, or by {100 * PRESSURE_RESOLUTION_REL:.0f} % with one run per bottom"),
    "normalised_pressure_double_lowest": paper.PaperClaim(
        text="the minima [of the average normal wall pressure] appears in the silo with double-opening bottom",
        source="seed 002, Sec. 3 and Fig. 9; Sec. 4",
        criterion="normal force on the whole bottom / weight of the bed still in the silo, at equal discharged "
                  "mass (f = 10-40 %): the double lowest by more than the seed spread (or "
                  f"{100 * PRESSURE_RESOLUTION_REL:.0f} % with one run per bottom)"),
    "arch_rate": paper.PaperClaim(
        text="arching occurs in both of the left and the right outlets of a double-opening bottom silo "
             "(arches at 4.7, 18 and 100 s)",
        source="seed 002, Sec. 3, Fig. 8",
        criterion=f"per grain passage through the seed's 0.04 m outlets: the seed's {SEED_ARCH_COUNT} arches in at "
                  f"most {SEED_MAX_PASSAGES:.0f} passages (100 s at <= {SEED_MAX_GRAINS_PER_S:.0f} grains/s) give a "
                  f"rate >= {SEED_MIN_ARCH_RATE:.1e}; ours is consistent when at least one arch formed and our "
                  f"{100 * ARCH_RATE_CONFIDENCE:.0f} % Poisson upper bound is >= that; not resolved while no arch "
                  f"formed in fewer than {3 / SEED_MIN_ARCH_RATE:.0f} passages (too few to exclude the seed's rate)"),
    "double_reading": paper.PaperClaim(
        text="[the double-opening bottom has] hopper angle 45 deg; arching and low pressure occur in a double-opening "
             "bottom silo",
        source="seed 002, Sec. 3 (angles 0, 45, 45 deg), Figs. 1b, 8, 9; Abstract",
        criterion="the reading of Fig. 1b that meets most of: the seed's 45 deg; the lowest mean bottom pressure at "
                  "equal mass (beyond the seed spread); arches at the 0.04 m outlets; slower than the flat bottom "
                  "(beyond the spread); outlet segments > 1.25 x the bottom mean (Figs. 3-5)"),
})

HEADLINES = (
    Headline("mean_flow_rate_kg_per_s", "mean flow rate", "kg/s"),
    Headline("mean_bottom_pressure_static_Pa", "mean bottom pressure at the opening", "Pa"),
    Headline("mean_bottom_pressure_discharge_Pa", "mean bottom pressure, discharge window", "Pa"),
    Headline("max_bottom_pressure_Pa", "largest segment pressure, discharge window", "Pa"),
    Headline("dead_zone_fraction", "dead-zone fraction", "1", in_max=False,
             why_not_in_max="seed 002's claim is where the dead zones are (flat-bottom corners), not a "
                            "number; the fraction of grains not yet moved after a fixed 1 s of discharge "
                            "depends on how much of the bed has left, i.e. on the bed height"),
)


def _finite(name, x):
    a = np.asarray(x, float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


# ---- discharge -------------------------------------------------------------------------

def outlet_index(exit_x, width: float, n_outlets: int) -> np.ndarray:
    """Outlet used by each grain: outlet j serves x in [j w/n, (j+1) w/n) [m]."""
    x = _finite("exit_x", exit_x)
    if n_outlets < 1 or width <= 0:
        raise ValueError("n_outlets, width: must be >= 1 and > 0")
    return np.clip((x // (width / n_outlets)).astype(int), 0, n_outlets - 1)


def mean_flow_rate(t, m, bed_mass: float) -> discharge.FlowRate:
    """Mean mass flow rate [kg/s] of one discharge curve (t [s] since opening, m [kg]).

    Least-squares slope of m(t) (:func:`analysis.discharge.mass_flow_rate`) between
    the times at which 10 % and min(80 %, f_end) of ``bed_mass`` [kg] had left, f_end
    being the fraction out at the end of the run — the same window for a run that
    emptied and for one cut short (0–f_end if f_end < 15 %).  Arch stalls inside the
    window are part of the mean (they are what delays a discharge).
    """
    t = _finite("t", t)
    m = _finite("m", m)
    if bed_mass <= 0:
        raise ValueError(f"bed_mass: must be > 0 kg, got {bed_mass!r}")
    if m.size == 0 or m[-1] <= 0:
        return discharge.FlowRate(0.0, 0.0, 0.0, float(t[-1]) if t.size else 0.0, 0.0)
    f_end = min(float(m[-1]) / bed_mass, 1.0)
    window = (0.1, min(0.8, f_end)) if f_end >= 0.15 else (0.0, f_end)
    return discharge.mass_flow_rate(t, m, bed_mass, window)


# ---- pressure ---------------------------------------------------------------------------

def segment_pressure(normal_force, segment_length, thickness: float) -> np.ndarray:
    """Normal pressure p = F_n / (L t) [Pa] of each segment.

    Parameters
    ----------
    normal_force : array (..., n_seg) [N]   normal force of the grains on each segment.
    segment_length : array (n_seg,) [m]    segment length in the x–z plane.
    thickness : float [m]                  thickness of the disc layer.
    """
    f = _finite("normal_force", normal_force)
    L = _finite("segment_length", segment_length)
    if np.any(L <= 0) or not (thickness > 0):
        raise ValueError("segment_length, thickness: must be > 0 m")
    return f / (L * thickness)


def window_mean(t, y, t0: float, t1: float) -> np.ndarray:
    """Mean of samples ``y`` (along axis 0) with t0 <= t <= t1 [s]; NaN if none."""
    t = np.asarray(t, float)
    sel = (t >= t0) & (t <= t1)
    y = np.asarray(y, float)
    if not sel.any():
        return np.full(y.shape[1:], np.nan)
    return y[sel].mean(axis=0)


def outlet_segments(n_segments: int, n_outlets: int) -> list:
    """Indices of the equal-length bottom segments that touch an outlet (symmetric
    bottoms of :func:`silolib.geometry.box.slot_silo_wall_segments`): outlet j sits at
    (2j + 1)/(2 n_outlets) of the bottom wall length."""
    out = set()
    for j in range(n_outlets):
        x = (2 * j + 1) * n_segments / (2 * n_outlets)
        if abs(x - round(x)) < 1e-9:
            out.update({int(round(x)) - 1, int(round(x))})
        else:
            out.add(int(math.floor(x)))
    return sorted(out)


# ---- comparisons at equal discharged mass -------------------------------------------------

#: discharged mass fractions at which the bottoms are compared (a run option of every level,
#: ``mass_fractions``; these are used for runs that stored none)
EQUAL_MASS_FRACTIONS = (0.1, 0.2, 0.3, 0.4)
#: each comparison averages over discharged fractions f ± this half-width
EQUAL_MASS_HALF_WIDTH = 0.05


def check_mass_fractions(fractions) -> tuple:
    """The discharged mass fractions of an equal-mass comparison, checked: finite numbers
    strictly between 0 and 1 (an empty list asks for no comparison).  ValueError naming
    ``mass_fractions`` otherwise."""
    try:
        vals = tuple(float(f) for f in fractions)
    except (TypeError, ValueError):
        raise ValueError(f"mass_fractions: expected a list of numbers in (0, 1), got {fractions!r}") from None
    bad = [f for f in vals if not (math.isfinite(f) and 0.0 < f < 1.0)]
    if bad:
        raise ValueError(f"mass_fractions: {bad} outside (0, 1) (fractions of the bed mass discharged)")
    return vals


def _window_fractions(f: float, half_width: float) -> tuple:
    return max(f - half_width, 0.0), min(f + half_width, 1.0)


def time_at_discharged_fraction(tt, mm, bed_mass: float, fraction: float) -> float:
    """First time [s] at which the cumulative discharged mass ``mm`` [kg] (at times
    ``tt`` [s], :func:`analysis.discharge.cumulative_discharge`) reached
    ``fraction`` × ``bed_mass``; NaN when it never did."""
    tt = _finite("tt", tt)
    mm = _finite("mm", mm)
    if bed_mass <= 0:
        raise ValueError(f"bed_mass: must be > 0 kg, got {bed_mass!r}")
    k = np.searchsorted(mm, fraction * bed_mass * (1 - 1e-12), side="left")
    return float(tt[k]) if k < len(tt) else math.nan


def _key(f: float) -> str:
    return f"{f:g}"


def flow_rate_at_mass_fractions(tt, mm, bed_mass: float, fractions=EQUAL_MASS_FRACTIONS,
                                half_width: float = EQUAL_MASS_HALF_WIDTH) -> dict:
    """Flow rate [kg/s] at equal discharged mass: for each fraction f, the least-squares
    slope of the cumulative discharge between the times at which f − h and f + h of
    ``bed_mass`` [kg] had left (h = ``half_width``).  A run compared at the same
    fractions of its bed compares its bottoms at equal bed mass left, whatever their
    speeds.  {"f": kg/s, or None when f + h was not reached}.
    """
    fr = check_mass_fractions(fractions)
    if not (0 < half_width < 0.5):
        raise ValueError(f"half_width: must be in (0, 0.5), got {half_width!r}")
    tt = _finite("tt", tt)
    mm = _finite("mm", mm)
    out = {}
    for f in fr:
        lo, hi = _window_fractions(f, half_width)
        if mm.size == 0 or mm[-1] < hi * bed_mass * (1 - 1e-12):
            out[_key(f)] = None
            continue
        try:
            out[_key(f)] = discharge.mass_flow_rate(tt, mm, bed_mass, (lo, hi)).rate_kg_per_s
        except ValueError:      # fewer than 3 exits in the window
            out[_key(f)] = None
    return out


def mean_at_mass_fractions(t, y, tt, mm, bed_mass: float, fractions=EQUAL_MASS_FRACTIONS,
                           half_width: float = EQUAL_MASS_HALF_WIDTH) -> dict:
    """Mean of the samples ``y`` (taken at times ``t`` [s] since the opening) while the
    discharged fraction was within f ± ``half_width`` (times from the cumulative
    discharge ``tt`` [s], ``mm`` [kg] of ``bed_mass``).  {"f": mean, or None when the
    window was not reached or holds no sample}."""
    fr = check_mass_fractions(fractions)
    t = _finite("t", t)
    y = _finite("y", y)
    out = {}
    for f in fr:
        lo, hi = _window_fractions(f, half_width)
        t0 = time_at_discharged_fraction(tt, mm, bed_mass, lo) if lo > 0 else 0.0
        t1 = time_at_discharged_fraction(tt, mm, bed_mass, hi)
        sel = (t >= t0) & (t <= t1) if math.isfinite(t1) else np.zeros(len(t), bool)
        out[_key(f)] = float(np.mean(y[sel])) if sel.any() else None
    return out


def bed_mass_left(t, tt, mm, bed_mass: float) -> np.ndarray:
    """Mass still in the silo [kg] at the times ``t`` [s since opening]: the bed mass
    minus the mass discharged by then (the few grains falling between the outlet plane
    and the exit level count as still in)."""
    t = _finite("t", t)
    k = np.searchsorted(_finite("tt", tt), t, side="right") - 1
    out = np.full(len(t), float(bed_mass))
    ok = k >= 0
    out[ok] -= np.asarray(mm, float)[k[ok]]
    return out


def normalised_bottom_force(t, total_normal_force, tt, mm, bed_mass: float) -> np.ndarray:
    """Normal force of the grains on the whole bottom [N] / weight of the bed still in the
    silo, M(t) g [N], at each sample time ``t`` [s since opening] (1 for a flat bottom
    carrying the whole bed; less where the side walls carry part by friction, Janssen)."""
    left = bed_mass_left(t, tt, mm, bed_mass)
    f = _finite("total_normal_force", total_normal_force)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(left > 0, f / (left * GRAVITY), np.nan)


# ---- time scale: the seed against Beverloo's law --------------------------------------------

#: Beverloo's shape coefficient k of (D − k d) (Beverloo et al. 1961: k ≈ 1.5 for spheres)
BEVERLOO_K = 1.5


def beverloo_2d_prefactor(grains_per_s: float, outlet_width_m: float, d_mean_m: float,
                          number_density_per_m2: float, k: float = BEVERLOO_K) -> float:
    """Prefactor C of the 2D Beverloo law Q = C n sqrt(g) (D − k d)^{3/2} [grains/s]
    that a measured rate implies (n [1/m²] number of discs per area of the bed, D the
    slot width, d the mean diameter [m]; the 2D form of Beverloo's law with the
    exponent 3/2, e.g. Mankoc et al., Granular Matter 9, 407 (2007)).  An order-one C
    is the usual value; far below 1 the rate is not that of a free-falling outlet."""
    free = outlet_width_m - k * d_mean_m
    if not (free > 0 and number_density_per_m2 > 0):
        raise ValueError(f"outlet_width_m: D − k d = {free:.4g} m must be > 0 (and n > 0)")
    return float(grains_per_s) / (number_density_per_m2 * math.sqrt(GRAVITY) * free ** 1.5)


def bed_number_density(params: dict, area_fraction: float = AREA_FRACTION_ESTIMATE) -> tuple:
    """(number-mean diameter [m], discs per unit bed area [1/m²]) of a run's grain mix at
    the packing ``area_fraction``."""
    ns, nl = int(params["n_small"]), int(params["n_large"])
    ds, dl = float(params["diameter_small_m"]), float(params["diameter_large_m"])
    n = ns + nl
    d_mean = (ns * ds + nl * dl) / n
    a_mean = math.pi / 4 * (ns * ds ** 2 + nl * dl ** 2) / n
    return d_mean, area_fraction / a_mean


# ---- arches -------------------------------------------------------------------------------

def arch_events(exit_time, exit_outlet, t_open: float, t_end: float, window_s: float,
                sample_t, grains_over, min_grains: int = ARCH_MIN_GRAINS) -> list:
    """Arches: intervals ≥ ``window_s`` [s] with no grain leaving an outlet while at
    least ``min_grains`` grains remain over it.

    Parameters
    ----------
    exit_time : array [s]       time each grain left.
    exit_outlet : array of int  outlet it left through.
    t_open, t_end : float [s]   outlet opening and end of the run.
    window_s : float [s]        shortest stop that counts.
    sample_t : array [s]        sample times of ``grains_over``.
    grains_over : array (n_samples, n_outlets)  grains over each outlet.

    Returns
    -------
    list of dict(outlet, t_s = t_start_s, t_end_s, duration_s, ongoing, broke_by) with
    times since the opening; ``ongoing`` when the stop lasts until the end of the run.
    ``broke_by`` says how the arch ended: "standing" (still there at the end),
    "other_outlet_flow" (another outlet let grains out during the last ``window_s``
    before the flow resumed: the bed above was moving) or "unforced" (no grain left
    anywhere in that window: nothing drives the bed, so the arch gave way by itself —
    the settling of the grains above it, or the slow relaxation of its contacts).
    """
    te = _finite("exit_time", exit_time)
    jo = np.asarray(exit_outlet, int)
    st = _finite("sample_t", sample_t)
    g = np.asarray(grains_over, float).reshape(len(st), -1)
    if window_s <= 0:
        raise ValueError(f"window_s: must be > 0 s, got {window_s!r}")
    events = []
    for j in range(g.shape[1]):
        times = np.sort(te[jo == j])
        starts = np.r_[t_open, times]
        ends = np.r_[times, t_end]
        for a, b in zip(starts, ends):
            if b - a < window_s:
                continue
            # grains over the outlet during the stop (median of the samples in it)
            sel = (st >= a) & (st <= b)
            n_over = np.median(g[sel, j]) if sel.any() else np.interp(a, st, g[:, j])
            if n_over >= min_grains:
                ongoing = bool(b >= t_end)
                if ongoing:
                    broke_by = "standing"
                else:
                    elsewhere = (jo != j) & (te >= b - window_s) & (te < b)
                    broke_by = "other_outlet_flow" if elsewhere.any() else "unforced"
                events.append(dict(outlet=int(j), t_s=float(a - t_open), t_start_s=float(a - t_open),
                                   t_end_s=float(b - t_open), duration_s=float(b - a), ongoing=ongoing,
                                   broke_by=broke_by))
    events.sort(key=lambda e: e["t_start_s"])
    return events


def flowing_timeline(exit_time, exit_outlet, n_outlets: int, t_open: float, t_end: float,
                     window_s: float, dt: float):
    """Which outlet is flowing: 1 where a grain left outlet j in the last ``window_s``.

    Returns (t [s since opening], flowing (n_t, n_outlets) of 0/1).
    """
    te = _finite("exit_time", exit_time)
    jo = np.asarray(exit_outlet, int)
    t = np.arange(0.0, max(t_end - t_open, dt) + 0.5 * dt, dt)
    out = np.zeros((len(t), n_outlets))
    for j in range(n_outlets):
        tj = np.sort(te[jo == j] - t_open)
        # number of exits in (t - window, t]
        n = np.searchsorted(tj, t, side="right") - np.searchsorted(tj, t - window_s, side="right")
        out[:, j] = (n > 0).astype(float)
    return t, out


def alternations(events) -> int:
    """Switches of the arching between outlets: an arch over a different outlet than the
    previous arch, where that previous arch broke (the flow resumed at its outlet) —
    seed 002's right outlet arched 4.7-13 s and then the left one.  Two outlets that
    clog one after the other for good (both arches still standing at the end) are no
    switch."""
    ev = sorted(events, key=lambda e: e["t_start_s"])
    return int(sum(1 for a, b in zip(ev[:-1], ev[1:]) if a["outlet"] != b["outlet"] and not a["ongoing"]))


#: contact tolerance of :func:`arch_grains`: two grains (or a grain and the bottom) touch
#: when their gap is below this fraction of the smaller radius
ARCH_CONTACT_TOL = 0.05


def _distance_to_ray(px, pz, ex, ez, ux, uz):
    """Distance [m] from points (px, pz) to the ray from (ex, ez) along the unit (ux, uz)."""
    t = np.maximum((px - ex) * ux + (pz - ez) * uz, 0.0)
    return np.hypot(px - ex - t * ux, pz - ez - t * uz)


def arch_grains(x, z, r, outlet_centre_m: float, outlet_width_m: float, hopper_angle_deg,
                tol: float = ARCH_CONTACT_TOL) -> np.ndarray:
    """The arch over one outlet: the chain of touching grains from the bottom wall left
    of the outlet to the bottom wall right of it that runs lowest.

    Parameters
    ----------
    x, z : arrays [m]   grain centres in the silo plane (outlet plane at z = 0).
    r : array [m]       grain radii.
    outlet_centre_m, outlet_width_m : float [m]   the outlet's centre x and width.
    hopper_angle_deg : float or (left, right) [deg]   angle of the bottom walls next to the
        outlet from the horizontal (0 = flat; the wall runs from each outlet edge up and away
        from it); a pair gives the two sides apart (a Λ roof beside a flat floor).
    tol : float   contact tolerance, a fraction of the smaller radius.

    Returns
    -------
    Indices (into x) of the arch grains, left anchor first; empty when no chain of
    touching grains spans the outlet (the outlet is not blocked by an arch).

    A chain's cost is the sum over its grains of (z + 2 r_max): the lowest chain with the
    fewest grains.  Grains touch when their centre distance is ≤ (r_i + r_j) + tol·min(r);
    a grain is anchored on a wall when its distance to that wall (a ray from the outlet
    edge) is ≤ r (1 + tol).
    """
    x, z, r = (_finite(n, v) for n, v in (("x", x), ("z", z), ("r", r)))
    if not (len(x) == len(z) == len(r)):
        raise ValueError(f"x, z, r: lengths differ ({len(x)}, {len(z)}, {len(r)})")
    if np.any(r <= 0):
        raise ValueError("r: radii must be > 0")
    if outlet_width_m <= 0:
        raise ValueError(f"outlet_width_m: must be > 0, got {outlet_width_m!r}")
    n = len(x)
    if n == 0:
        return np.zeros(0, int)
    a_l, a_r = (math.radians(v) for v in (np.broadcast_to(np.asarray(hopper_angle_deg, float), (2,))))
    half = 0.5 * outlet_width_m
    d_left = _distance_to_ray(x, z, outlet_centre_m - half, 0.0, -math.cos(a_l), math.sin(a_l))
    d_right = _distance_to_ray(x, z, outlet_centre_m + half, 0.0, math.cos(a_r), math.sin(a_r))
    left = d_left <= r * (1 + tol)
    right = d_right <= r * (1 + tol)
    dist = np.hypot(x[:, None] - x[None, :], z[:, None] - z[None, :])
    touch = dist <= r[:, None] + r[None, :] + tol * np.minimum(r[:, None], r[None, :])
    np.fill_diagonal(touch, False)
    cost = z + 2.0 * r.max()          # > 0 for every grain above z = -2 r_max
    if np.any(cost <= 0):
        keep = cost > 0
        cost = np.where(keep, cost, np.inf)
    # Dijkstra from every left anchor (dense: the snapshots hold a few hundred grains)
    best = np.where(left, cost, np.inf)
    prev = np.full(n, -1)
    done = np.zeros(n, bool)
    while True:
        open_ = np.where(~done & np.isfinite(best))[0]
        if open_.size == 0:
            return np.zeros(0, int)
        k = open_[np.argmin(best[open_])]
        if right[k]:
            path = [k]
            while prev[path[-1]] >= 0:
                path.append(prev[path[-1]])
            return np.array(path[::-1], int)
        done[k] = True
        nb = np.where(touch[k] & ~done)[0]
        cand = best[k] + cost[nb]
        better = cand < best[nb]
        best[nb[better]] = cand[better]
        prev[nb[better]] = k


def grains_before_first_arch(exit_time, exit_outlet, events, t_open: float, n_outlets: int) -> list:
    """Per outlet, the number of grains that left through it before its first arch
    (the first avalanche), or None when that outlet never arched."""
    te = _finite("exit_time", exit_time)
    jo = np.asarray(exit_outlet, int)
    out = []
    for j in range(n_outlets):
        first = [e["t_start_s"] for e in events if e["outlet"] == j]
        out.append(int(np.sum((jo == j) & (te - t_open <= min(first) + 1e-12))) if first else None)
    return out



# ---- flow pattern -------------------------------------------------------------------------

def dead_zone_fraction(ids0, pos0, ids1, pos1, threshold_m: float) -> float:
    """Fraction of the grains present at the opening (``ids0``, ``pos0`` (n, 2) [m])
    that are still in the silo in the later snapshot (``ids1``, ``pos1``) and moved
    less than ``threshold_m`` [m]."""
    ids0 = np.asarray(ids0, int)
    ids1 = np.asarray(ids1, int)
    p0 = _finite("pos0", pos0).reshape(len(ids0), -1)
    p1 = _finite("pos1", pos1).reshape(len(ids1), -1)
    if len(ids0) == 0:
        raise ValueError("ids0: no grains")
    index = {int(i): k for k, i in enumerate(ids0)}
    k0 = np.array([index[int(i)] for i in ids1 if int(i) in index], int)
    k1 = np.array([k for k, i in enumerate(ids1) if int(i) in index], int)
    if k0.size == 0:
        return 0.0
    disp = np.linalg.norm(p1[k1] - p0[k0], axis=1)
    return float(np.sum(disp < threshold_m) / len(ids0))


def layer_index(z0, layer_thickness_m: float) -> np.ndarray:
    """Colour layer (0/1 alternating) of each grain from its height at the opening."""
    if layer_thickness_m <= 0:
        raise ValueError("layer_thickness_m: must be > 0")
    return (np.floor(_finite("z0", z0) / layer_thickness_m).astype(int) % 2)


# ---- arch grains of a run ---------------------------------------------------------------------

def describe_arches(events, fields, t_open: float, outlet_centres, outlet_width_m: float,
                    hopper_angle_deg, wall_angles_deg=None) -> list:
    """Adds the arch grains to each arch event (in place) from the run's arch snapshots.

    For an event over outlet j the first snapshot of that outlet taken during the stop
    is searched with :func:`arch_grains`; the event gets ``n_arch_grains`` (0 when no
    chain spans the outlet, None when the run stored no snapshot for it),
    ``arch_grain_ids`` and ``arch_top_m`` (highest grain top of the arch above the outlet
    plane [m]).  ``wall_angles_deg``: per outlet the (left, right) wall angles [deg]
    (the run's ``outlet_wall_angles_deg``), else ``hopper_angle_deg`` on both sides.
    Returns, per event with a snapshot, the grains of that snapshot (x, z, r [m]) and the
    arch indices, for the figure.
    """
    views = []
    if "arch_snapshot_time" not in fields:
        for e in events:
            e.update(n_arch_grains=None, arch_grain_ids=[], arch_top_m=None)
        return views
    st = np.atleast_1d(fields["arch_snapshot_time"].data).astype(float)
    so = np.atleast_1d(fields["arch_snapshot_outlet"].data).astype(int)
    rows = np.asarray(fields["arch_snapshot_grains"].data, float).reshape(-1, 5)
    for e in events:
        j = e["outlet"]
        sel = np.where((so == j) & (st >= t_open + e["t_start_s"] - 1e-9) & (st <= t_open + e["t_end_s"] + 1e-9))[0]
        if sel.size == 0:
            e.update(n_arch_grains=None, arch_grain_ids=[], arch_top_m=None)
            continue
        k = int(sel[0])
        g = rows[rows[:, 0] == k]
        angles = hopper_angle_deg if wall_angles_deg is None else tuple(wall_angles_deg[j])
        found = arch_grains(g[:, 2], g[:, 3], g[:, 4], outlet_centres[j], outlet_width_m, angles)
        e.update(n_arch_grains=int(found.size), arch_grain_ids=[int(i) for i in g[found, 1]],
                 arch_top_m=float(np.max(g[found, 3] + g[found, 4])) if found.size else None)
        views.append(dict(outlet=j, t_s=float(st[k] - t_open), x=g[:, 2], z=g[:, 3], r=g[:, 4], arch=found,
                          centre=outlet_centres[j]))
    return views


# ---- one run ----------------------------------------------------------------------------------

def _pressure_window_s(rec, t_end: float, t_open: float) -> float:
    """The discharge window of the pressure means [s]: the run's setting, else its level's."""
    level = rec.settings.get("level", "quick")
    return float(rec.settings.get("pressure_window_s",
                                  LEVELS.get(level, {}).get("run", {}).get("pressure_window_s", t_end - t_open)))


def run_arrays(rec) -> dict:
    """The arrays of one run that its numbers and figures come from (times since the opening).

    Returns a dict of
    ``series``: t [s], pressure (n_t, n_seg) [Pa], mean_bottom (n_t,) [Pa], tt, mm (cumulative
    discharge [s], [kg]), ex_t [s], ex_m [kg], outlet (outlet of each exit), t_end [s];
    ``geometry``: width, outlet_width [m], angle [deg], n_outlets, height [m] (outline top);
    ``pattern``: the flow-pattern snapshot (about half the bed left, seed Fig. 6): time [s],
    initial_ids, initial_positions_xz, last_ids, last_pos, last_vel;
    ``events``: the arch events (:func:`arch_events`, with :func:`describe_arches`' arch grains);
    ``arches``: the arch views of :func:`describe_arches`;
    ``static``, ``dynamic``: segment means at rest and in the discharge window [Pa];
    ``rate``: the :class:`analysis.discharge.FlowRate`;
    ``equal_mass``: fractions, flow_rate, pressure (mean over the segments [Pa]) and
    normalised (bottom normal force / current bed weight) at each fraction ({"f": value}),
    span (lowest, highest fraction of the windows) and segments (each segment's mean over
    that span [Pa]);
    ``outlet_segments``: the segments touching an outlet edge; plus t_open, t_end (run times [s]),
    window (arch window [s]), p_window (pressure window [s]), k_last (last snapshot index).
    """
    p = rec.params
    a = rec.attrs
    t = rec.time
    t_open = float(a["outlet_open_time_s"])
    t_end = max(float(t[-1]), float(a.get("discharge_end_time_s", t[-1])))   # the run may end between samples
    n_out = int(a["n_outlets"])
    width = float(p["silo_width_m"])
    window = float(rec.settings.get("arch_window_s", 1.0))
    f = rec.fields
    ex_t, ex_m, ex_x = f["exit_time"].data, f["exit_mass"].data, f["exit_x"].data
    outlet = outlet_index(ex_x, width, n_out) if len(ex_x) else np.zeros(0, int)
    bed_mass = float(a["bed_mass_kg"])
    tt, mm = discharge.cumulative_discharge(ex_t, ex_m, t_open)
    rate = mean_flow_rate(tt, mm, bed_mass)
    pres = segment_pressure(rec.series("bottom_segment_normal_force"), f["segment_length"].data,
                            float(a["pressure_thickness_m"]))
    p_window = _pressure_window_s(rec, t_end, t_open)
    static = window_mean(t, pres, t_open - 0.05, t_open)
    dynamic = window_mean(t, pres, t_open, min(t_open + p_window, t_end))
    events = arch_events(ex_t, outlet, t_open, t_end, window, t, rec.series("grains_over_outlet"))
    wall_angles = a.get("outlet_wall_angles_deg")      # per outlet (left, right); older runs: one angle
    views = describe_arches(events, f, t_open, [float(c) for c in np.atleast_1d(f["outlet_centres"].data)],
                            float(a["outlet_width_m"]), float(a["hopper_angle_deg"]), wall_angles)
    # comparisons at equal discharged mass (fractions: the run's option, else the default)
    fractions = check_mass_fractions(rec.settings.get("mass_fractions", EQUAL_MASS_FRACTIONS))
    ts = t - t_open
    total_force = np.asarray(rec.series("bottom_segment_normal_force"), float).sum(axis=1)
    normalised = normalised_bottom_force(ts, total_force, tt, mm, bed_mass)
    ok = np.isfinite(normalised)
    equal_mass = dict(
        fractions=fractions,
        flow_rate=flow_rate_at_mass_fractions(tt, mm, bed_mass, fractions),
        pressure=mean_at_mass_fractions(ts, pres.mean(axis=1), tt, mm, bed_mass, fractions),
        normalised=mean_at_mass_fractions(ts[ok], normalised[ok], tt, mm, bed_mass, fractions) if ok.any()
        else {_key(fr): None for fr in fractions},
    )
    if fractions:
        lo = _window_fractions(min(fractions), EQUAL_MASS_HALF_WIDTH)[0]
        hi = _window_fractions(max(fractions), EQUAL_MASS_HALF_WIDTH)[1]
        t_lo = time_at_discharged_fraction(tt, mm, bed_mass, lo) if lo > 0 else 0.0
        t_hi = time_at_discharged_fraction(tt, mm, bed_mass, hi)
        equal_mass["span"] = (lo, hi)
        equal_mass["segments"] = (window_mean(ts, pres, t_lo, t_hi) if math.isfinite(t_hi)
                                  else np.full(pres.shape[1], np.nan))
    else:
        equal_mass["span"] = None
        equal_mass["segments"] = np.full(pres.shape[1], np.nan)
    seg_out = ([int(k) for k in np.atleast_1d(f["outlet_segments"].data)] if "outlet_segments" in f
               else outlet_segments(pres.shape[1], n_out))
    profile = (np.asarray(f["bottom_profile_xz"].data, float) if "bottom_profile_xz" in f else None)
    k_last = int(a["n_snapshots"]) - 1
    n0 = len(f["initial_ids"].data)
    k_pat = int(np.argmin([abs(len(f[f"snapshot_{k}_ids"].data) / n0 - 0.5) for k in range(k_last + 1)]))
    return dict(
        t_open=t_open, t_end=t_end, window=window, p_window=p_window, k_last=k_last, rate=rate,
        static=static, dynamic=dynamic, events=events, arches=views, equal_mass=equal_mass,
        outlet_segments=seg_out,
        series=dict(t=t - t_open, pressure=pres, mean_bottom=pres.mean(axis=1), tt=tt, mm=mm,
                    ex_t=ex_t - t_open, ex_m=ex_m, outlet=outlet, t_end=t_end - t_open),
        geometry=dict(width=width, outlet_width=float(a["outlet_width_m"]), angle=float(a["hopper_angle_deg"]),
                      n_outlets=n_out, height=float(np.max(f["initial_positions_xz"].data[:, 1])) + 0.02,
                      profile=profile, wall_angles=wall_angles),
        pattern=dict(time=float(f["snapshot_time"].data[k_pat] - t_open),
                     initial_ids=f["initial_ids"].data, initial_positions_xz=f["initial_positions_xz"].data,
                     last_ids=f[f"snapshot_{k_pat}_ids"].data, last_pos=f[f"snapshot_{k_pat}_positions_xz"].data,
                     last_vel=f[f"snapshot_{k_pat}_velocities_xz"].data),
    )


def analyze_run(rec) -> dict:
    """The numbers of one run record: one flat, JSON-safe dict (headline keys of
    :data:`HEADLINES` among them)."""
    p = rec.params
    a = rec.attrs
    f = rec.fields
    arr = run_arrays(rec)
    t_open, t_end, rate, static, dynamic = arr["t_open"], arr["t_end"], arr["rate"], arr["static"], arr["dynamic"]
    events = arr["events"]
    ex_t, ex_m = f["exit_time"].data, f["exit_mass"].data
    outlet = arr["series"]["outlet"]
    n_out = int(a["n_outlets"])
    bed_mass = float(a["bed_mass_kg"])
    seg_out = arr["outlet_segments"]
    k_last = arr["k_last"]
    em = arr["equal_mass"]
    per_outlet_count = [int(np.sum(outlet == j)) for j in range(n_out)]
    d_large = float(p["diameter_large_m"])
    d_thr = DEAD_ZONE_THRESHOLD_D * d_large
    dead = dead_zone_fraction(f["initial_ids"].data, f["initial_positions_xz"].data,
                              f[f"snapshot_{k_last}_ids"].data, f[f"snapshot_{k_last}_positions_xz"].data, d_thr)
    out = dict(
        bottom=p["bottom"], state_id=rec.state_id, n_grains=int(a["n_grains_bed"]),
        timestep_s=float(a["timestep_s"]), timestep_fraction=float(a["timestep_fraction"]),
        discharge_time_s=t_end - t_open, bed_mass_kg=bed_mass,
        # run files written before discharge_end was recorded: "empty" is certain when
        # every grain left, otherwise the reason is unknown
        discharge_end=str(a.get("discharge_end", "empty" if len(ex_t) == int(a["n_grains_bed"]) else "not recorded")),
        discharged_mass_kg=float(np.sum(ex_m)), discharged_fraction=float(np.sum(ex_m) / bed_mass),
        discharged_mass_per_outlet_kg=[float(np.sum(ex_m[outlet == j])) for j in range(n_out)],
        mean_flow_rate_kg_per_s=rate.rate_kg_per_s, mean_flow_rate_se_kg_per_s=rate.rate_se_kg_per_s,
        mean_flow_rate_grains_per_s=rate.rate_kg_per_s / (bed_mass / float(a["n_grains_bed"])),
        max_bottom_pressure_Pa=float(np.nanmax(dynamic)),
        max_static_bottom_pressure_Pa=float(np.nanmax(static)),
        mean_bottom_pressure_static_Pa=float(np.nanmean(static)),
        mean_bottom_pressure_discharge_Pa=float(np.nanmean(dynamic)),
        pressure_window_s=min(arr["p_window"], t_end - t_open),
        outlet_segments=seg_out,
        outlet_segment_pressure_ratio=float(np.nanmean(dynamic[seg_out]) / np.nanmean(dynamic)),
        segment_pressure_static_Pa=[float(v) for v in static],
        segment_pressure_discharge_Pa=[float(v) for v in dynamic],
        dead_zone_fraction=dead, dead_zone_threshold_m=d_thr,
        arch_events=events, n_arch_events=len(events), arch_alternations=alternations(events),
        # arches that broke (flow resumed at that outlet), e.g. under the other outlet's flow
        n_arches_broken=sum(1 for e in events if not e["ongoing"]),
        grains_before_first_arch=grains_before_first_arch(ex_t, outlet, events, t_open, n_out),
        arch_window_s=arr["window"], arch_grains_recorded="arch_snapshot_time" in f,
        outlet_width_m=float(a["outlet_width_m"]), outlet_over_d_large=float(a["outlet_width_m"]) / d_large,
        seed=int(p["seed"]),
        cpu_time_s=float(a["cpu_time_s"]),
        particle_steps=int(a["particle_steps"]), level=rec.settings.get("level", "?"),
        pattern_snapshot_time_s=arr["pattern"]["time"],
        # the double bottom's reading, the damping and the time steps (older runs: the defaults)
        double_bottom_reading=(a.get("double_bottom_reading") or None) if p["bottom"] == "double" else None,
        zeta=float(a.get("damping_ratio_grain", 1.0)), zeta_cap=float(p.get("max_damping_ratio", 1.0)),
        settle_timestep_s=float(a.get("settle_timestep_s", a["timestep_s"])),
        discharge_timestep_s=float(a.get("discharge_timestep_s", a["timestep_s"])),
        damped_critical_timestep_s=a.get("damped_critical_timestep_s"),
        # comparisons at equal discharged mass
        mass_fractions=list(em["fractions"]),
        flow_rate_at_mass_fraction=em["flow_rate"],
        bottom_pressure_at_mass_fraction=em["pressure"],
        normalised_bottom_pressure=em["normalised"],
        equal_mass_span=list(em["span"]) if em["span"] else None,
        segment_pressure_equal_mass_Pa=[_none_if_nan(v) for v in em["segments"]],
        passages_per_outlet=per_outlet_count,
        n_small=int(p["n_small"]), n_large=int(p["n_large"]),
        diameter_small_m=float(p["diameter_small_m"]), diameter_large_m=float(p["diameter_large_m"]),
        outlets_alternate=None,      # set below from the arch events
    )
    out["outlets_alternate"] = outlets_alternate(out)
    return out


def _none_if_nan(v):
    v = float(v)
    return v if math.isfinite(v) else None


def outlets_alternate(case: dict):
    """Whether the arching switched between outlets (:func:`alternations` ≥ 1) in a
    two-outlet run that could show it (:func:`arch_resolved`); None for a one-outlet
    bottom or a run too short to tell."""
    if len(case.get("passages_per_outlet", [0])) < 2 or not arch_resolved(case):
        return None
    return bool(case["arch_alternations"] >= 1)


# ---- the comparison with the seed ------------------------------------------------------------------

def extreme(values: dict, which: str) -> tuple:
    """(key, relative margin) of the largest (``which="highest"``) or smallest
    (``"lowest"``) of ``values``: margin = (v_1st - v_2nd) / |v_2nd| for the highest,
    (v_2nd - v_1st) / |v_2nd| for the lowest [1] (>= 0)."""
    if which not in ("highest", "lowest"):
        raise ValueError(f"which: 'highest' or 'lowest', got {which!r}")
    if len(values) < 2:
        raise ValueError(f"values: need at least two to order, got {len(values)}")
    order = sorted(values, key=values.get)
    if which == "highest":
        return order[-1], (values[order[-1]] - values[order[-2]]) / abs(values[order[-2]])
    return order[0], (values[order[1]] - values[order[0]]) / abs(values[order[1]])


def is_extreme(values: dict, want: str, which: str, resolution_rel: float) -> bool:
    """True when ``want`` is the ``which`` ("highest" / "lowest") of ``values`` by a
    relative margin > ``resolution_rel`` over the next one (inside it the two are equal)."""
    key, margin = extreme(values, which)
    return key == want and margin > resolution_rel


def _listing(values: dict, unit: str, digits: int = 4) -> str:
    return ", ".join(f"{b} {values[b]:.{digits}g}" for b in BOTTOM_ORDER if b in values) + f" {unit}"


def _ordering_rows(quantity: str, values: dict, resolution: float, unit: str, claims, key: str) -> list:
    """Rows for "highest: flat" and "lowest: double" of one quantity (``claims`` =
    (highest claim, lowest claim) of :data:`PAPER`)."""
    rows = []
    for which, want, claim in (("highest", "flat", claims[0]), ("lowest", "double", claims[1])):
        got, margin = extreme(values, which)
        rows.append(paper.row(f"{quantity}: {which}", PAPER[claim], f"{got} ({_listing(values, unit)})",
                              holds=is_extreme(values, want, which, resolution), headline=f"{key}_{which}",
                              note=f"{got} {which} by {100 * margin:.1f} % over the next; resolution "
                                   f"{100 * resolution:.0f} %"))
    return rows


def arch_resolved(case: dict) -> bool:
    """Whether a double-bottom run can show the seed's arching: it discharged at least
    until the seed's first arch (:data:`PAPER` ``first_arch_s``), or emptied, or arched."""
    return bool(case["discharge_time_s"] >= PAPER["first_arch_s"].lo or case["discharge_end"] == "empty"
                or case["n_arch_events"] > 0)


def report_rows(by_bottom: dict) -> list:
    """Rows comparing the bottoms with seed 002's claims (``by_bottom``: bottom -> case)."""
    missing = [b for b in BOTTOM_ORDER if b not in by_bottom]
    if missing:
        why = f"no run of the {', '.join(missing)} bottom(s) in this results folder"
        return [paper.row(q, PAPER[k], why, holds=None, headline=h) for q, k, h in (
            ("highest mean flow rate", "flat_fastest", "flow_rate_highest"),
            ("mean bottom pressure: highest", "mean_pressure_flat_highest", "pressure_discharge_highest"),
            ("mean bottom pressure: lowest", "mean_pressure_double_lowest", "pressure_discharge_lowest"),
            ("dead zones in the flat bottom", "dead_zones_flat", "dead_zone_flat"))]
    c = {b: by_bottom[b] for b in BOTTOM_ORDER}
    rows = []
    q = {b: c[b]["mean_flow_rate_kg_per_s"] for b in BOTTOM_ORDER}
    got, margin = extreme(q, "highest")
    rows.append(paper.row("highest mean flow rate", PAPER["flat_fastest"], f"{got} ({_listing(q, 'kg/s')})",
                          holds=is_extreme(q, "flat", "highest", FLOW_RATE_RESOLUTION_REL),
                          headline="flow_rate_highest",
                          note=f"{got} fastest by {100 * margin:.1f} % over the next (formal s.e. of the slopes "
                               f"<= {max(c[b]['mean_flow_rate_se_kg_per_s'] for b in BOTTOM_ORDER):.2g} kg/s)"))
    w = c["flat"]["pressure_window_s"]
    rows += _ordering_rows("mean bottom pressure at rest (before opening)",
                           {b: c[b]["mean_bottom_pressure_static_Pa"] for b in BOTTOM_ORDER},
                           STATIC_PRESSURE_RESOLUTION_REL, "Pa",
                           ("static_pressure_flat_highest", "static_pressure_double_lowest"), "pressure_static")
    rows += _ordering_rows(f"mean bottom pressure, first {w:.3g} s of discharge",
                           {b: c[b]["mean_bottom_pressure_discharge_Pa"] for b in BOTTOM_ORDER},
                           PRESSURE_RESOLUTION_REL, "Pa", ("mean_pressure_flat_highest", "mean_pressure_double_lowest"),
                           "pressure_discharge")
    rows += _ordering_rows(f"max segment pressure, first {w:.3g} s of discharge",
                           {b: c[b]["max_bottom_pressure_Pa"] for b in BOTTOM_ORDER},
                           MAX_SEGMENT_RESOLUTION_REL, "Pa", ("max_pressure_flat_highest", "max_pressure_double_lowest"),
                           "max_segment_pressure")
    ratio = {b: c[b]["outlet_segment_pressure_ratio"] for b in BOTTOM_ORDER}
    rows.append(paper.row("segments next to the outlets carry the highest pressure (discharge window)",
                          PAPER["outlet_segments_highest"],
                          "outlet segments / all segments: " + _listing(ratio, "", 3).strip(),
                          holds=all(v > 1 + MAX_SEGMENT_RESOLUTION_REL for v in ratio.values()),
                          headline="outlet_segment_pressure"))
    d = c["double"]
    per = [sum(1 for e in d["arch_events"] if e["outlet"] == j) for j in (0, 1)]
    resolved = arch_resolved(d)
    rows.append(paper.row("arching alternates between the two outlets (double)", PAPER["arch_alternation"],
                          f"{d['n_arch_events']} arch events (left {per[0]}, right {per[1]}), "
                          f"{d['arch_alternations']} alternations in {d['discharge_time_s']:.3g} s",
                          holds=d["arch_alternations"] >= 1, headline="arch_alternation", resolved=resolved,
                          not_resolved_why="" if resolved else
                          f"the discharge lasted {d['discharge_time_s']:.3g} s ({100 * d['discharged_fraction']:.0f} % "
                          f"out, no arch) and ended before the seed's first arch at {PAPER['first_arch_s'].lo:g} s; "
                          "the arching study empties the bed"))
    dz = {b: c[b]["dead_zone_fraction"] for b in BOTTOM_ORDER}
    got = max(dz, key=dz.get)
    others = max(v for b, v in dz.items() if b != "flat")
    rows.append(paper.row("dead zones in the flat bottom (largest dead-zone fraction)", PAPER["dead_zones_flat"],
                          f"{got} ({_listing(dz, '', 3).strip()})",
                          holds=dz["flat"] - others > DEAD_ZONE_RESOLUTION, headline="dead_zone_flat",
                          note=f"grains present at the opening that moved < {c['flat']['dead_zone_threshold_m']:.4g} m "
                               f"by the last snapshot, over all"))
    rows.append(paper.row("time step [s]", None, c["flat"]["timestep_s"], headline="timestep",
                          ours_text=f"{c['flat']['timestep_s']:.4g} s ({c['flat']['timestep_fraction']:.3g} x "
                                    "sqrt(m_min/kn_wall))",
                          note=f"a setting: the seed runs at {SEED_TIMESTEP_S:g} s (Table 1); at the seed's step "
                               "the flow rates changed by <= 4.3 % and the bottom-mean pressures by <= 6.8 %, of the "
                               "size of the realisation noise (docs/silo_bottoms_2d.md 'Time step')"))
    return rows


def level_state_id(level: str, bottom: str):
    """state_id of the level's own run of ``bottom`` (its table row: the level's overrides
    and the bottom), None for an unknown level."""
    try:
        return params_for_level(SCENARIO, level, {"bottom": bottom}).state_id
    except ValueError:
        return None


def base_cases(cases: list) -> dict:
    """One case per bottom: the level's own run of that bottom when the folder holds it
    (a study's runs in the same folder do not replace it), else the run with the largest
    time step (the production step; the time-step study's smaller steps are extra
    runs).  bottom -> case."""
    by_bottom = {}
    for c in cases:
        if c["state_id"] == level_state_id(c.get("level", "?"), c["bottom"]):
            by_bottom.setdefault(c["bottom"], c)
    for c in sorted(cases, key=lambda c: -c["timestep_s"]):
        by_bottom.setdefault(c["bottom"], c)
    return by_bottom


#: keys of an extra run (a run that is not its bottom's base case) kept in the summary
EXTRA_RUN_KEYS = ("bottom", "state_id", "timestep_s", "mean_flow_rate_kg_per_s",
                  "mean_bottom_pressure_discharge_Pa", "max_bottom_pressure_Pa")


# ---- orderings with a seed spread, and arching rates ---------------------------------------------

def order_verdict(samples: dict, want: str, which: str, resolution_rel: float = 0.0) -> str:
    """Whether ``want`` is the ``which`` ("highest" / "lowest") of ``samples``
    ({bottom: [value per seed]}, None entries dropped), the seed spread deciding.

    Each bottom's values span a range, widened by ± ``resolution_rel``/2 of each value
    (for single runs: two values within the realisation noise overlap).  Returns
    "holds" when ``want``'s range lies beyond every other range in that direction,
    "contradicted" when some other range lies wholly beyond ``want``'s, "equal" when
    they overlap (a difference inside the spread is no ordering), "no data" when
    ``want`` or every other bottom has no value.
    """
    if which not in ("highest", "lowest"):
        raise ValueError(f"which: 'highest' or 'lowest', got {which!r}")
    if not resolution_rel >= 0:
        raise ValueError(f"resolution_rel: must be >= 0, got {resolution_rel!r}")

    def span(vals):
        v = np.array([x for x in vals if x is not None and math.isfinite(x)], float)
        if v.size == 0:
            return None
        h = 0.5 * resolution_rel * np.abs(v)
        return float(np.min(v - h)), float(np.max(v + h))

    ranges = {b: span(v) for b, v in samples.items()}
    mine = ranges.get(want)
    others = {b: r for b, r in ranges.items() if b != want and r is not None}
    if mine is None or not others:
        return "no data"
    beaten, contra = 0, 0
    for lo, hi in others.values():
        if which == "highest":
            beaten += mine[0] > hi
            contra += lo > mine[1]
        else:
            beaten += mine[1] < lo
            contra += hi < mine[0]
    if contra:
        return "contradicted"
    return "holds" if beaten == len(others) else "equal"


def combine_verdicts(verdicts) -> str:
    """One verdict over several fractions: "contradicted" if any is, "holds" if all do,
    "equal" otherwise ("no data" when none has data)."""
    v = [x for x in verdicts if x != "no data"]
    if not v:
        return "no data"
    if "contradicted" in v:
        return "contradicted"
    return "holds" if all(x == "holds" for x in v) else "equal"


def poisson_upper_rate(k: int, n: float, confidence: float = ARCH_RATE_CONFIDENCE) -> float:
    """Upper confidence bound on a per-trial rate after ``k`` events in ``n`` trials
    (Poisson: the λ with P(X <= k | λ) = 1 − confidence, divided by n; for k = 0 it is
    −ln(1 − confidence)/n ≈ 3/n at 95 %)."""
    if n <= 0:
        raise ValueError(f"n: need > 0 trials, got {n!r}")
    if not (isinstance(k, (int, np.integer)) and k >= 0):
        raise ValueError(f"k: must be an integer >= 0, got {k!r}")
    alpha = 1.0 - confidence

    def cdf(lam):
        term, tot = math.exp(-lam), math.exp(-lam)
        for i in range(1, k + 1):
            term *= lam / i
            tot += term
        return tot

    lo, hi = 0.0, max(10.0, 10.0 * (k + 1))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cdf(mid) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) / n


def arch_rate_summary(double_cases: list, outlet_width_m: float | None = None) -> dict:
    """Arching per grain passage in the double-bottom runs at the seed's outlet width:
    passages (grains through the two outlets), arches, our rate and its Poisson upper
    bound, the seed's lower bound (:data:`SEED_MIN_ARCH_RATE`) and whether the runs can
    tell (an arch formed, or enough passages to exclude the seed's rate)."""
    w = SiloBottoms2DParams().outlet_width_double_m if outlet_width_m is None else outlet_width_m
    runs = [c for c in double_cases if c.get("outlet_width_m") is not None and abs(c["outlet_width_m"] - w) < 1e-9]
    n = float(sum(sum(c.get("passages_per_outlet", [])) for c in runs))
    k = int(sum(c["n_arch_events"] for c in runs))
    upper = poisson_upper_rate(k, n) if n > 0 else None
    resolved = k > 0 or (upper is not None and upper < SEED_MIN_ARCH_RATE)
    return dict(n_runs=len(runs), passages=n, arches=k, rate=k / n if n > 0 else None, rate_upper=upper,
                seed_min_rate=SEED_MIN_ARCH_RATE, resolved=bool(resolved),
                consistent=bool(k > 0 and upper is not None and upper >= SEED_MIN_ARCH_RATE),
                broke_by=sorted({e["broke_by"] for c in runs for e in c["arch_events"]}),
                outlets_alternate=[c.get("outlets_alternate") for c in runs])


def arch_runs(cases: list) -> list:
    """The arch record of every double-bottom case: when, where, how long and how each
    arch broke, passages per outlet, and whether the outlets alternated."""
    keys = ("t_s", "outlet", "duration_s", "broke_by")
    return [dict(state_id=c["state_id"], seed=c.get("seed"), reading=c.get("double_bottom_reading"),
                 n_grains=c.get("n_grains"), outlet_width_m=c.get("outlet_width_m"),
                 discharge_time_s=c["discharge_time_s"],
                 discharge_end=c["discharge_end"], passages_per_outlet=c.get("passages_per_outlet"),
                 arch_events=[{k: e.get(k) for k in keys} for e in c["arch_events"]],
                 outlets_alternate=c.get("outlets_alternate"))
            for c in cases if c["bottom"] == "double"]


_VERDICT_HOLDS = {"holds": True, "equal": False, "contradicted": False, "no data": None}


def _fraction_listing(per_fraction: dict, unit: str, digits: int = 3) -> str:
    parts = []
    for f, vals in per_fraction.items():
        got = [f"{b} {v:.{digits}g}" for b, v in vals.items() if v is not None]
        parts.append(f"{100 * float(f):.0f} %: " + (", ".join(got) if got else "not reached"))
    return "; ".join(parts) + f" {unit}"


def equal_mass_rows(by_bottom: dict) -> list:
    """Rows comparing the bottoms at equal discharged mass, one run per bottom (resolution:
    the realisation noise of single runs)."""
    if any(b not in by_bottom for b in BOTTOM_ORDER):
        return []
    c = {b: by_bottom[b] for b in BOTTOM_ORDER}
    fractions = c["flat"].get("mass_fractions") or []
    rows = []
    for key, claim, which, want, res, unit, label in (
            ("flow_rate_at_mass_fraction", "flat_fastest_equal_mass", "highest", "flat", FLOW_RATE_RESOLUTION_REL,
             "kg/s", "flow rate at equal discharged mass"),
            ("bottom_pressure_at_mass_fraction", "pressure_flat_highest_equal_mass", "highest", "flat",
             PRESSURE_RESOLUTION_REL, "Pa", "mean bottom pressure at equal discharged mass: highest"),
            ("bottom_pressure_at_mass_fraction", "pressure_double_lowest_equal_mass", "lowest", "double",
             PRESSURE_RESOLUTION_REL, "Pa", "mean bottom pressure at equal discharged mass: lowest"),
            ("normalised_bottom_pressure", "normalised_pressure_double_lowest", "lowest", "double",
             PRESSURE_RESOLUTION_REL, "", "bottom force / current bed weight at equal discharged mass: lowest")):
        per = {_key(float(f)): {b: (c[b].get(key) or {}).get(_key(float(f))) for b in BOTTOM_ORDER}
               for f in fractions}
        verdicts = [order_verdict({b: [v] for b, v in vals.items()}, want, which, res) for vals in per.values()]
        overall = combine_verdicts(verdicts)
        unreached = [f"{100 * float(f):.0f} %" for f, vals in per.items() if any(v is None for v in vals.values())]
        rows.append(paper.row(label, PAPER[claim], _fraction_listing(per, unit),
                              holds=_VERDICT_HOLDS[overall], headline=f"{claim}",
                              resolved=overall != "no data",
                              not_resolved_why="no fraction reached by all three bottoms" if overall == "no data"
                              else "",
                              note=f"one run per bottom: {overall} (resolution {100 * res:.0f} %)"
                                   + (f"; not reached by every bottom: {', '.join(unreached)}" if unreached else "")))
    return rows


def time_scale_row(by_bottom: dict) -> list:
    """Our discharge rate [grains/s] against the seed's bound, with the 2D Beverloo
    prefactor each implies for the flat bottom's outlet."""
    if "flat" not in by_bottom or "n_small" not in by_bottom["flat"]:
        return []
    c = by_bottom["flat"]
    d_mean, n_area = bed_number_density(c)
    ours = c["mean_flow_rate_grains_per_s"]
    w = c["outlet_width_m"]
    c_ours = beverloo_2d_prefactor(ours, w, d_mean, n_area)
    c_seed = beverloo_2d_prefactor(SEED_MAX_GRAINS_PER_S, w, d_mean, n_area)
    return [paper.row("flat bottom: mean discharge rate [grains/s]", PAPER["seed_time_scale"], ours,
                      headline="flow_time_scale", ours_text=f"{ours:.0f} grains/s",
                      note=f"2D Beverloo Q = C n sqrt(g) (D - {BEVERLOO_K:g} d)^1.5 for D = {w:g} m: ours C = "
                           f"{c_ours:.2f}, the seed's bound C <= {c_seed:.2f} (an order-one C is a free-falling "
                           f"outlet; the seed's time scale needs one {ours / SEED_MAX_GRAINS_PER_S:.0f}x smaller; "
                           f"the damping study tests its literal dashpot)")]


def arch_rate_row(cases: list) -> list:
    """Arching per passage through the seed's 0.04 m outlets, all double runs of the folder."""
    dbl = [c for c in cases if c["bottom"] == "double"]
    if not dbl:
        return []
    a = arch_rate_summary(dbl)
    if a["n_runs"] == 0:
        return []
    ub = f"{a['rate_upper']:.2g}" if a["rate_upper"] is not None else "-"
    text = (f"{a['arches']} arch(es) in {a['passages']:.0f} passages ({a['n_runs']} run(s)); rate < {ub} per passage "
            f"({100 * ARCH_RATE_CONFIDENCE:.0f} %)")
    if a["arches"]:
        text += f"; broke by: {', '.join(a['broke_by'])}"
    return [paper.row("arching per grain passage, double bottom at the seed's 0.04 m outlets", PAPER["arch_rate"],
                      text, holds=a["consistent"], headline="arch_rate", resolved=a["resolved"],
                      not_resolved_why="" if a["resolved"] else
                      f"no arch in {a['passages']:.0f} passages: fewer than the {3 / SEED_MIN_ARCH_RATE:.0f} needed to "
                      f"exclude the seed's rate >= {SEED_MIN_ARCH_RATE:.1e} (the reference level runs the seed's "
                      f"7500-disc bed for longer)")]


def damping_rows_from_cases(cases: list) -> list:
    """The damping study's rows (``damping_study``) from the cases that carry them: one
    per (ζ, bottom), sorted by ζ and bottom."""
    rows = [dict(zeta=c["zeta"], zeta_cap=c["zeta_cap"], bottom=c["bottom"], timestep_s=c["discharge_timestep_s"],
                 settle_timestep_s=c["settle_timestep_s"], grains_per_s=c["mean_flow_rate_grains_per_s"],
                 mean_flow_rate_kg_per_s=c["mean_flow_rate_kg_per_s"], arched=bool(c["n_arch_events"] > 0),
                 n_arch_events=c["n_arch_events"], discharged_fraction=c["discharged_fraction"],
                 discharge_time_s=c["discharge_time_s"], n_grains=c["n_grains"], seed=c["seed"],
                 outlet_width_m=c["outlet_width_m"], cpu_time_s=c["cpu_time_s"], state_id=c["state_id"])
            for c in cases]
    return sorted(rows, key=lambda r: (r["zeta"], BOTTOM_ORDER.index(r["bottom"]), r["seed"]))


def summarize(cases: list) -> Summary:
    """Summary numbers (``cases``: the base case of each bottom, in :data:`BOTTOM_ORDER`;
    ``extra_runs``: the others' main numbers; ``arch_runs``: every double-bottom run's
    arches; ``damping_study`` when the folder holds runs at several damping caps) and the
    report rows."""
    if not cases:
        raise ValueError("cases: no run to summarize")
    by_bottom = base_cases(cases)
    chosen = [by_bottom[b] for b in BOTTOM_ORDER if b in by_bottom]
    extra = [{k: c[k] for k in EXTRA_RUN_KEYS} for c in cases if all(c is not b for b in chosen)]
    numbers = dict(cases=chosen, extra_runs=extra, arch_runs=arch_runs(cases))
    if len({c.get("zeta_cap", 1.0) for c in cases}) > 1:
        numbers["damping_study"] = damping_rows_from_cases(cases)
    rows = report_rows(by_bottom) + equal_mass_rows(by_bottom) + time_scale_row(by_bottom) + arch_rate_row(cases)
    return Summary(numbers=numbers, report=rows)


# ---- the arching study (yade_scripts/tables/silo_bottoms_2d.arches.table) ----------------------

#: keys of one run of the arching study
ARCH_STUDY_RUN_KEYS = ("state_id", "outlet_width_m", "outlet_over_d_large", "seed", "n_grains", "discharge_end",
                       "discharge_time_s", "discharged_fraction", "n_arch_events", "arch_alternations",
                       "arch_events", "n_arches_broken", "arch_grains_recorded", "grains_before_first_arch",
                       "mean_flow_rate_kg_per_s", "cpu_time_s", "arch_window_s")


def arch_study_rows(cases: list) -> list:
    """The arching study's rows from the cases of its runs: the double-bottom ones, widest
    outlet first, then by seed."""
    rows = [{k: c[k] for k in ARCH_STUDY_RUN_KEYS} for c in cases if c["bottom"] == "double"]
    return sorted(rows, key=lambda r: (-r["outlet_width_m"], r["seed"]))


def build_arches(runs) -> dict:
    """The arching study from the run records of its table: arching of the double bottom
    against the outlet width.  One row per double-bottom run — outlet width D [m],
    D / d_large, seed, how the discharge ended, the fraction discharged, the arch events
    (outlet, start and duration [s], arch grains), the alternations between outlets, the
    broken arches and the grains through each outlet before its first arch — and a summary
    per outlet width."""
    rows = arch_study_rows([analyze_run(r) for r in runs])
    if not rows:
        raise ValueError("runs: no double-bottom run among the arching study's runs")
    by_width = {}
    for r in rows:
        by_width.setdefault(r["outlet_width_m"], []).append(r)
    return dict(
        study="arches", runs=rows, cpu_time_s=float(sum(r["cpu_time_s"] for r in rows)),
        by_outlet_width=[dict(outlet_width_m=w, outlet_over_d_large=rs[0]["outlet_over_d_large"], n_runs=len(rs),
                              runs_with_arches=sum(1 for r in rs if r["n_arch_events"] > 0),
                              runs_with_alternation=sum(1 for r in rs if r["arch_alternations"] > 0),
                              runs_with_broken_arch=sum(1 for r in rs if r["n_arches_broken"] > 0),
                              runs_jammed=sum(1 for r in rs if r["discharge_end"] == "jammed"),
                              mean_discharged_fraction=float(np.mean([r["discharged_fraction"] for r in rs])))
                         for w, rs in sorted(by_width.items(), reverse=True)],
    )


def arches_report_rows(study: dict) -> list:
    """Report row of the arching study: alternations over the seed's outlet width
    (:class:`SiloBottoms2DParams` default) in the emptied double bottoms."""
    seed_width_m = SiloBottoms2DParams().outlet_width_double_m
    widths = study["by_outlet_width"]
    seed_w = [w for w in widths if abs(w["outlet_width_m"] - seed_width_m) < 1e-9]
    listing = "; ".join(f"D = {1e3 * w['outlet_width_m']:.0f} mm (D/d = {w['outlet_over_d_large']:.2f}): "
                        f"{w['runs_with_arches']}/{w['n_runs']} runs arched, {w['runs_with_alternation']} alternated, "
                        f"{w.get('runs_with_broken_arch', 0)} with an arch that broke, {w['runs_jammed']} jammed"
                        for w in widths)
    n_grains = sorted({r["n_grains"] for r in study["runs"]})
    ours = f"{listing} ({'/'.join(map(str, n_grains))} discs, run until empty or jammed; {study.get('source', '?')})"
    alt = sum(w["runs_with_alternation"] for w in seed_w)
    return [paper.row(f"arching study: arches over the seed's {seed_width_m:g} m outlets, emptied double bottom",
                      PAPER["arch_alternation"], ours, holds=bool(seed_w) and alt > 0, headline="arch_study_alternation",
                      note=f"{sum(w['n_runs'] for w in seed_w)} runs at the seed's width")]


# ---- the damping study (yade_scripts/tables/silo_bottoms_2d.damping.table) -------------------------

def _cases_of(runs) -> list:
    out = []
    for r in runs:
        c = analyze_run(r)
        c.setdefault("cpu_time_s", float(r.attrs.get("cpu_time_s", 0.0)))
        out.append(c)
    return out


def _order_text(values: dict, unit: str) -> str:
    return " > ".join(f"{b} {values[b]:.4g}" for b in sorted(values, key=values.get, reverse=True)) + f" {unit}"


def build_damping(runs) -> dict:
    """The damping study from the run records of its table (:func:`damping_study_from_cases`)."""
    return damping_study_from_cases(_cases_of(runs))


def damping_study_from_cases(cases: list) -> dict:
    """The damping study from its cases (:func:`analyze_run` of each run): per (ζ, bottom) the time step,
    the discharge rate in grains/s and kg/s and whether an arch formed (``damping_study``);
    per ζ the order of the bottoms (ties inside the single-run resolution are "equal"),
    the slowing against the lowest ζ, and whether the largest ζ (the seed's literal
    dashpot) brings the flat bottom's rate down to the seed's time scale
    (<= :data:`SEED_MAX_GRAINS_PER_S`), i.e. whether the literal damping should be adopted."""
    if not cases:
        raise ValueError("runs: no run among the damping study's runs")
    rows = damping_rows_from_cases(cases)
    zetas = sorted({round(r["zeta"], 6) for r in rows})
    base = {r["bottom"]: r for r in rows if round(r["zeta"], 6) == zetas[0]}
    by_zeta = []
    for z in zetas:
        rz = {r["bottom"]: r for r in rows if round(r["zeta"], 6) == z}
        rates = {b: rz[b]["mean_flow_rate_kg_per_s"] for b in BOTTOM_ORDER if b in rz}
        entry = dict(zeta=z, timestep_s=min(r["timestep_s"] for r in rz.values()), flow_rate_kg_per_s=rates,
                     grains_per_s={b: rz[b]["grains_per_s"] for b in rates},
                     slowdown_vs_lowest_zeta={b: (base[b]["grains_per_s"] / rz[b]["grains_per_s"]
                                                  if b in base and rz[b]["grains_per_s"] > 0 else None) for b in rates},
                     arched={b: rz[b]["arched"] for b in rates})
        if len(rates) == 3:
            entry["fastest"], entry["fastest_margin"] = extreme(rates, "highest")
            entry["flat_fastest"] = order_verdict({b: [v] for b, v in rates.items()}, "flat", "highest",
                                                  FLOW_RATE_RESOLUTION_REL)
            entry["order"] = _order_text(rates, "kg/s")
        by_zeta.append(entry)
    top = by_zeta[-1]
    flat_top = top["grains_per_s"].get("flat")
    reached = bool(flat_top is not None and flat_top <= SEED_MAX_GRAINS_PER_S)
    return dict(study="damping", damping_study=rows, by_zeta=by_zeta, literal_zeta=top["zeta"],
                seed_max_grains_per_s=SEED_MAX_GRAINS_PER_S, seed_time_scale_reached=reached,
                adopt_literal_damping=reached, cpu_time_s=float(sum(r["cpu_time_s"] for r in rows)))


def damping_report_rows(study: dict) -> list:
    top = study["by_zeta"][-1]
    flat = top["grains_per_s"].get("flat")
    slow = top["slowdown_vs_lowest_zeta"].get("flat")
    n = sorted({r["n_grains"] for r in study["damping_study"]})
    rows = [paper.row(f"damping study: flat bottom's rate at zeta = {top['zeta']:.3g} (the seed's literal dashpot) "
                      "[grains/s]", PAPER["seed_time_scale"], flat, headline="damping_time_scale",
                      ours_text=(f"{flat:.0f} grains/s ("
                                 + (f"{slow:.2f}x slower than at zeta = {study['by_zeta'][0]['zeta']:.3g}; "
                                    if slow is not None else "")
                                 + f"{'/'.join(map(str, n))} discs; {study.get('source', '?')})")
                      if flat is not None else "no flat run",
                      note=("the literal damping gives the seed's time scale: adopt it"
                            if study["seed_time_scale_reached"] else "the literal damping does not slow the flow to the seed's time scale: the seed's "
                                 "times are inconsistent with Beverloo's law for its own outlets (a reading of its "
                                 "units or of its figures), not explained by its dashpot"))]
    if "flat_fastest" in top:
        rows.append(paper.row(f"damping study: fastest bottom at zeta = {top['zeta']:.3g}", PAPER["flat_fastest"],
                              top["order"], holds=top["flat_fastest"] == "holds", headline="damping_flat_fastest",
                              note="; ".join(f"zeta {e['zeta']:.3g}: {e.get('order', 'incomplete')}"
                                             for e in study["by_zeta"])))
    return rows


def damping_section(study: dict) -> list:
    lines = ["| ζ | bottom | Δt [s] | grains/s | kg/s | discharged | arched | CPU s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in study["damping_study"]:
        lines.append(f"| {r['zeta']:.3g} | {r['bottom']} | {r['timestep_s']:.3g} | {r['grains_per_s']:.0f} | "
                     f"{r['mean_flow_rate_kg_per_s']:.4g} | {100 * r['discharged_fraction']:.0f} % | "
                     f"{'yes' if r['arched'] else 'no'} | {r['cpu_time_s']:.0f} |")
    return lines


# ---- comparisons at equal mass with seed spread (silo_bottoms_2d.equal_mass.table) ----------------

#: the quantities compared at equal discharged mass: (case key, claim, which, bottom wanted, unit)
EQUAL_MASS_CLAIMS = (
    ("flow_rate_at_mass_fraction", "flat_fastest_equal_mass", "highest", "flat", "kg/s"),
    ("bottom_pressure_at_mass_fraction", "pressure_flat_highest_equal_mass", "highest", "flat", "Pa"),
    ("bottom_pressure_at_mass_fraction", "pressure_double_lowest_equal_mass", "lowest", "double", "Pa"),
    ("normalised_bottom_pressure", "normalised_pressure_double_lowest", "lowest", "double", "1"),
)


def _reading_of(c: dict) -> str:
    """The bottom's name, and for the double its reading (runs made before the readings
    were recorded are the W)."""
    if c["bottom"] != "double":
        return c["bottom"]
    return c.get("double_bottom_reading") or "w_hoppers"


def build_equal_mass(runs) -> dict:
    """The equal-mass study from the run records of its table (:func:`equal_mass_from_cases`)."""
    return equal_mass_from_cases(_cases_of(runs))


def equal_mass_from_cases(cases: list) -> dict:
    """Flow rates and bottom pressures at equal discharged mass, 3 seeds per bottom: per
    bottom and fraction the values of each seed; per claim and fraction whether it holds
    beyond the seed spread (:func:`order_verdict`: ranges that overlap are "equal")."""
    cases = [c for c in cases if c["bottom"] != "double" or _reading_of(c) == "w_hoppers"]
    if not cases:
        raise ValueError("runs: no run among the equal-mass study's runs")
    fractions = sorted({float(f) for c in cases for f in c["mass_fractions"]})
    values = {}
    for key, *_ in EQUAL_MASS_CLAIMS:
        values[key] = {_key(f): {b: [(c[key] or {}).get(_key(f)) for c in cases if c["bottom"] == b]
                                 for b in BOTTOM_ORDER} for f in fractions}
    verdicts = {}
    for key, claim, which, want, unit in EQUAL_MASS_CLAIMS:
        per = {}
        for f, samples in values[key].items():
            single = max(len(v) for v in samples.values()) < 2
            res = (FLOW_RATE_RESOLUTION_REL if "flow" in key else PRESSURE_RESOLUTION_REL) if single else 0.0
            per[f] = order_verdict(samples, want, which, res)
        verdicts[claim] = dict(per_fraction=per, overall=combine_verdicts(per.values()))
    seeds = {b: sorted(c["seed"] for c in cases if c["bottom"] == b) for b in BOTTOM_ORDER}
    return dict(study="equal_mass", fractions=fractions, half_width=EQUAL_MASS_HALF_WIDTH, seeds=seeds,
                values=values, verdicts=verdicts,
                runs=[{k: c[k] for k in ("state_id", "bottom", "seed", "n_grains", "mean_flow_rate_kg_per_s",
                                         "flow_rate_at_mass_fraction", "bottom_pressure_at_mass_fraction",
                                         "normalised_bottom_pressure", "discharge_time_s", "discharged_fraction",
                                         "cpu_time_s")} for c in cases],
                cpu_time_s=float(sum(c["cpu_time_s"] for c in cases)))


def _spread_text(samples: dict, digits: int = 3) -> str:
    out = []
    for b, v in samples.items():
        v = [x for x in v if x is not None]
        if v:
            out.append(f"{b} {min(v):.{digits}g}-{max(v):.{digits}g}" if len(v) > 1 else f"{b} {v[0]:.{digits}g}")
    return ", ".join(out)


def equal_mass_report_rows(study: dict) -> list:
    rows = []
    n = {b: len(v) for b, v in study["seeds"].items()}
    for key, claim, which, want, unit in EQUAL_MASS_CLAIMS:
        v = study["verdicts"][claim]
        per = v["per_fraction"]
        text = "; ".join(f"{100 * float(f):.0f} %: {_spread_text(study['values'][key][f])} ({per[f]})" for f in per)
        rows.append(paper.row(f"equal-mass study ({', '.join(f'{b} {k}' for b, k in n.items())} seeds): "
                              f"{which} {key.replace('_', ' ')}", PAPER[claim], f"{text} {unit}",
                              holds=_VERDICT_HOLDS[v["overall"]], headline=f"study_{claim}",
                              resolved=v["overall"] != "no data",
                              not_resolved_why="no fraction reached by all bottoms" if v["overall"] == "no data"
                              else "",
                              note=f"{v['overall']}: ranges over the seeds (min-max); overlapping ranges are 'equal' "
                                   f"({study.get('source', '?')})"))
    return rows


def equal_mass_section(study: dict) -> list:
    """Markdown table: per quantity and fraction, each bottom's range over the seeds and the verdicts."""
    lines = ["| quantity | fraction | " + " | ".join(BOTTOM_ORDER) + " | verdicts |",
             "|---|---|" + "---|" * len(BOTTOM_ORDER) + "---|"]
    for key, claim, which, want, unit in EQUAL_MASS_CLAIMS:
        if claim == "pressure_double_lowest_equal_mass":
            continue                       # the same numbers as the row above
        for f, samples in study["values"][key].items():
            cells = []
            for b in BOTTOM_ORDER:
                v = [x for x in samples.get(b, []) if x is not None]
                cells.append("-" if not v else (f"{min(v):.4g}-{max(v):.4g}" if len(v) > 1 else f"{v[0]:.4g}"))
            verdicts = ", ".join(f"{c.split('_equal_mass')[0]}: {study['verdicts'][c]['per_fraction'][f]}"
                                 for k, c, *_ in EQUAL_MASS_CLAIMS if k == key)
            lines.append(f"| {key.replace('_', ' ')} [{unit}] | {100 * float(f):.0f} % | " + " | ".join(cells)
                         + f" | {verdicts} |")
    return lines


# ---- the double bottom's readings (silo_bottoms_2d.double_readings.table) ----------------------------

#: the criteria a reading of Fig. 1b is judged by (name, what)
READING_CRITERIA = (
    ("angle_45", "the seed's 45 deg for the double bottom (Sec. 3)"),
    ("lowest_pressure", "lowest mean bottom pressure at equal mass of flat, hopper and this reading, beyond the "
                        "seed spread (Fig. 9, Sec. 4)"),
    ("arches", "arches at the 0.04 m outlets (Fig. 8)"),
    ("slower_than_flat", "slower than the flat bottom beyond the seed spread (Sec. 3: the flat is fastest)"),
    ("outlet_segments_high", f"outlet segments > {1 + MAX_SEGMENT_RESOLUTION_REL:g} x the bottom mean at equal mass "
                             "(Figs. 3-5)"),
)


def _span_mean(c: dict):
    v = [x for x in (c.get("segment_pressure_equal_mass_Pa") or []) if x is not None]
    return float(np.mean(v)) if v else None


def _outlet_ratio(c: dict, seg_out: list):
    v = c.get("segment_pressure_equal_mass_Pa") or []
    if not v or any(x is None for x in v):
        return None
    return float(np.mean([v[k] for k in seg_out]) / np.mean(v))


def build_double_readings(runs) -> dict:
    """The readings study from the run records of its table (:func:`double_readings_from_cases`)."""
    return double_readings_from_cases(_cases_of(runs))


def double_readings_from_cases(cases: list) -> dict:
    """The three readings of the double bottom side by side, with the flat and hopper
    bottoms of the same runs' settings: per reading (3 seeds) the flow rate, the
    bottom pressure at equal mass (mean over the segments while 5-45 % of the bed left,
    and per segment), its ratio to the current bed weight, the outlet segments' share,
    the arches; the criteria of :data:`READING_CRITERIA` and the reading that meets
    most of them (``most_consistent_reading``; a tie names all tied)."""
    groups = {}
    for c in cases:
        groups.setdefault(_reading_of(c), []).append(c)
    readings = [r for r in DOUBLE_READINGS if r in groups]
    if not readings:
        raise ValueError("runs: no double-bottom run among the readings study's runs")
    seg_out = {}
    for c in cases:
        seg_out.setdefault(_reading_of(c), c.get("outlet_segments") or outlet_segments(10, 2 if c["bottom"] == "double"
                                                                                      else 1))
    out = {}
    for name, cs in groups.items():
        segs = np.array([[np.nan if x is None else x for x in (c.get("segment_pressure_equal_mass_Pa") or [])]
                         for c in cs], float)
        out[name] = dict(
            n_runs=len(cs), seeds=sorted(c["seed"] for c in cs),
            mean_flow_rate_kg_per_s=[c["mean_flow_rate_kg_per_s"] for c in cs],
            grains_per_s=[c["mean_flow_rate_grains_per_s"] for c in cs],
            pressure_equal_mass_Pa=[_span_mean(c) for c in cs],
            normalised_equal_mass=[_nanmean_dict(c["normalised_bottom_pressure"]) for c in cs],
            segment_pressure_equal_mass_Pa=_column_means(segs),
            outlet_segments=seg_out[name],
            outlet_segment_ratio=[_outlet_ratio(c, seg_out[name]) for c in cs],
            n_arch_events=int(sum(c["n_arch_events"] for c in cs)),
            passages=int(sum(sum(c.get("passages_per_outlet") or []) for c in cs)),
            arch_events=[dict(seed=c["seed"], **{k: e[k] for k in ("t_s", "outlet", "duration_s", "broke_by")})
                         for c in cs for e in c["arch_events"]],
            outlets_alternate=[c.get("outlets_alternate") for c in cs],
            cpu_time_s=float(sum(c["cpu_time_s"] for c in cs)))
    criteria = {}
    for r in readings:
        g = out[r]
        pres = {b: out[b]["pressure_equal_mass_Pa"] for b in ("flat", "hopper") if b in out}
        pres[r] = g["pressure_equal_mass_Pa"]
        rates = {r: g["mean_flow_rate_kg_per_s"]}
        if "flat" in out:
            rates["flat"] = out["flat"]["mean_flow_rate_kg_per_s"]
        ratios = [x for x in g["outlet_segment_ratio"] if x is not None]
        criteria[r] = dict(
            angle_45=r in ("w_hoppers", "lambda_roof"),
            lowest_pressure=order_verdict(pres, r, "lowest") == "holds" if len(pres) > 1 else None,
            arches=g["n_arch_events"] > 0,
            slower_than_flat=order_verdict(rates, "flat", "highest") == "holds" if "flat" in rates else None,
            outlet_segments_high=bool(ratios) and float(np.mean(ratios)) > 1 + MAX_SEGMENT_RESOLUTION_REL)
    score = {r: sum(1 for v in criteria[r].values() if v) for r in readings}
    best = max(score.values())
    winners = [r for r in readings if score[r] == best]
    return dict(study="double_readings", readings=out, criteria=criteria, score=score,
                most_consistent_reading=winners[0] if len(winners) == 1 else None, tied_readings=winners,
                criteria_text=dict(READING_CRITERIA),
                cpu_time_s=float(sum(g["cpu_time_s"] for g in out.values())))


def _column_means(a: np.ndarray) -> list:
    """Mean of each column over the finite entries (None where a column has none)."""
    if a.size == 0:
        return []
    return [float(np.mean(col[np.isfinite(col)])) if np.isfinite(col).any() else None for col in a.T]


def _nanmean_dict(d: dict):
    v = [x for x in (d or {}).values() if x is not None]
    return float(np.mean(v)) if v else None


def readings_report_rows(study: dict) -> list:
    parts = []
    for r, crit in study["criteria"].items():
        met = [k for k, v in crit.items() if v]
        parts.append(f"{r} {study['score'][r]}/{len(crit)} ({', '.join(met) or 'none'})")
    best = study["most_consistent_reading"]
    name = best or " = ".join(study["tied_readings"])
    measured = ("lowest_pressure", "arches", "slower_than_flat")
    holds = any(all(c.get(k) for k in measured) for c in study["criteria"].values())
    return [paper.row("double bottom: the reading of Fig. 1b most consistent with the seed", PAPER["double_reading"],
                      f"{name} ({'; '.join(parts)})", holds=holds, headline="double_reading",
                      note=("no reading meets the measured claims (lowest pressure, arches, slower than the flat) "
                            "together" if not holds else "a reading meets lowest pressure, arches and slower than flat")
                           + f" ({study.get('source', '?')})")]


def readings_section(study: dict) -> list:
    lines = ["| reading | runs | kg/s | p at equal mass [Pa] | bottom force / bed weight | outlet segments / mean | "
             "arches (passages) | criteria met |", "|---|---|---|---|---|---|---|---|"]
    for r, g in study["readings"].items():
        crit = study["criteria"].get(r, {})

        def rng(v, d=4):
            v = [x for x in v if x is not None]
            return "-" if not v else (f"{min(v):.{d}g}-{max(v):.{d}g}" if len(v) > 1 else f"{v[0]:.{d}g}")
        lines.append(f"| {r} | {g['n_runs']} | {rng(g['mean_flow_rate_kg_per_s'])} | "
                     f"{rng(g['pressure_equal_mass_Pa'])} | {rng(g['normalised_equal_mass'], 3)} | {rng(g['outlet_segment_ratio'], 3)} | "
                     f"{g['n_arch_events']} ({g['passages']}) | "
                     f"{', '.join(k for k, v in crit.items() if v) if crit else '(reference bottom)'} |")
    return lines


STUDIES = {
    "arches": Study(
        title="silo_bottoms_2d: arching of the double bottom against the outlet width (beds emptied)",
        required_keys=("runs", "by_outlet_width"), report_rows=arches_report_rows, build=build_arches),
    "damping": Study(
        title="silo_bottoms_2d: the seed's damping (zeta = 1, 10 and its literal 51) on a 1250-disc bed",
        required_keys=("damping_study", "by_zeta", "seed_time_scale_reached"), report_rows=damping_report_rows,
        section=damping_section, build=build_damping),
    "equal_mass": Study(
        title="silo_bottoms_2d: flow rates and bottom pressures at equal discharged mass, 3 seeds per bottom",
        required_keys=("values", "verdicts", "seeds"), report_rows=equal_mass_report_rows,
        section=equal_mass_section, build=build_equal_mass),
    "double_readings": Study(
        title="silo_bottoms_2d: three readings of the double bottom (W of hoppers, flat plate with two slots, "
              "Lambda roof)",
        required_keys=("readings", "criteria", "most_consistent_reading"), report_rows=readings_report_rows,
        section=readings_section, build=build_double_readings),
}
