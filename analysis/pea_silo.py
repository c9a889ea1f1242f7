"""pea_silo analysis: emptying times, bed height h(t), fractional-oscillator fits,
blockage and the early-warning test of seed 000 (Blaszczyk, Kotela & Leszczynski,
/work/shared/seeds/000_*).

The scenario interface (:mod:`analysis.scenario`): :data:`PAPER`, :data:`HEADLINES`,
:func:`analyze_run` (one run record -> one flat dict) and :func:`summarize` (every
case -> the numbers of ``summary.json`` and the report rows).  Pure code: the results
folder is read and written by :mod:`analysis.pipeline`, the figures are drawn by
:mod:`analysis.figures.pea_silo` (which recomputes h(t) with :func:`height_record`).

Definitions (stated wherever a number is reported)
--------------------------------------------------
* t = 0 is the opening of the outlet.
* m(t) [kg]: mass of the grains that have crossed the outlet plane
  (``exit_cross_time``; older files only have the removal time 2 d below it).
* T_d [s]: time at which 99 % of the bed mass has left
  (:func:`analysis.discharge.emptying_time`).
* h(t) [m]: equivalent bed height from the mass still in the silo at constant bulk
  density, A(h) = A(h_bed) M(t)/M_0 with A the silo's x–z cross-section below h
  (hopper included; :func:`analysis.discharge.bed_height_from_mass` with
  ``PeaSiloParams.bed_cross_section_m2``).
* T_h [s]: first time h(t) ≤ 1 % of h_bed (the h(t)-based emptying time).
* the run stops when no grain left for ``blocked_window_s`` (a run option, stated in
  the run file) with grains still in the silo.  Outcome: "emptied" (99 % out),
  "emptied_holdup" (stopped with ≤ 5 % of the bed left, wet grains stuck to the walls;
  T = time the last grain left), "blocked" (stopped with > 5 % left: an arch),
  "truncated" (still flowing at the level's cap).
* record kinds for the fit: "complete" (T_d reached), "blocked", "truncated"
  (the level's cap on the discharge time was reached with the silo still flowing).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from analysis import discharge, fractional
from analysis.paper import PaperClaim, PaperRange, PaperValue, row
from analysis.scenario import Headline, Study, Summary
from silolib.constants import GRAVITY
from silolib.params.pea_silo import DEFAULT_GATE_SPEED_M_S, PeaSiloParams

SCENARIO = "pea_silo"
EMPTY_FRACTION = 0.99          # T_d: this fraction of the bed mass has left
H_EMPTY_FRACTION = 0.01        # T_h: h(t) first below this fraction of h_bed
N_FIT_SAMPLES = 200            # samples of h(t) used in a fit
EARLY_FRACTIONS = (0.2, 0.3, 0.5)
HOLDUP_MAX_FRACTION = 0.05     # a stopped flow with at most this mass fraction left is "emptied with hold-up"
LAMBDA_POSITIVE = 0.1          # a fitted λ counts as "> 0" above this (dry fits sit at the bound 0)
FREE_SURFACE_BINS = 8          # x-bins of the free-surface sampler across the 0.073 m width (1.4 d each)
FREE_SURFACE_TOP_K = 3         # per bin: median top of this many highest grains (about one surface layer)
LOAD_WINDOW_S = 0.04           # wall load before opening: mean of the samples this long before it

# --------------------------------------------------------------------------------------
# paper values (seed 000) and their tolerances
# --------------------------------------------------------------------------------------
SEED = "seed 000"

#: α tolerance: how much α moves with the definition of h(t) alone (measured on the same
#: runs: hopper-corrected height 0.72 against mass-proportional height ≈ 0.80 at quick,
#: 0.655 against 0.771 at smoke; docs/pea_silo.md "Reading of the results").  The paper's
#: h(t) is read from camera images, ours from the mass: a difference below this is not
#: a difference of the flow.
ALPHA_TOLERANCE = 0.1
ALPHA_TOLERANCE_REASON = ("the paper gives no uncertainty; α moves by 0.08–0.12 with the definition of "
                          "h(t) alone (hopper-corrected vs mass-proportional height of the same runs, "
                          "docs/pea_silo.md)")
#: λ tolerance: 2x the largest standard error of a fitted λ on our records that flowed
#: and then blocked (0.21, quick level, docs/pea_silo.md per-run table).
LAMBDA_TOLERANCE = 2 * 0.21
LAMBDA_TOLERANCE_REASON = ("the paper gives no uncertainty; 2x the largest standard error of a fitted λ on "
                           "our records that flowed and then blocked (0.21, quick, docs/pea_silo.md)")
#: wet emptying times: 2x the seed-to-seed spread of the wet T measured at quick level
#: (±12 % at 0.06 c_max, docs/pea_silo.md "Speed against error").
WET_T_TOLERANCE_REL = 2 * 0.12
WET_T_TOLERANCE_REASON = ("the paper's T is DEM + fit with no uncertainty; 2x our seed-to-seed spread of the "
                          "wet emptying time (±12 % at 0.06 c_max, quick, docs/pea_silo.md)")

PAPER = {
    "T_d": PaperValue(0.88, "s", f"{SEED}, Sec. 2 (experiment, dry pea, h_bed = 0.21 m, Fig. 2a)",
                      uncertainty=0.04),
    "T_at_0.1_cmax": PaperValue(25.34, "s", f"{SEED}, Sec. 4 (T ∈ {{0.88; 25.34; 31.31}}, Fig. 3b: "
                                "c = 0.1 c_max, DEM)", tolerance_rel=WET_T_TOLERANCE_REL,
                                reason=WET_T_TOLERANCE_REASON),
    "T_at_0.25_cmax": PaperValue(31.31, "s", f"{SEED}, Sec. 4 (T ∈ {{0.88; 25.34; 31.31}}, Fig. 3c: "
                                 "c = 0.25 c_max, DEM)", tolerance_rel=WET_T_TOLERANCE_REL,
                                 reason=WET_T_TOLERANCE_REASON),
    "mass_flow_alpha_lambda": PaperClaim(
        "α → 1, λ → 0 (mass flow)", f"{SEED}, Sec. 4 (Fig. 3a, c = 0)",
        f"mean fitted α ≥ 1 − {ALPHA_TOLERANCE:g} and mean λ ≤ {LAMBDA_TOLERANCE:g} over the dry runs "
        f"(α: {ALPHA_TOLERANCE_REASON}; λ: {LAMBDA_TOLERANCE_REASON})"),
    "irregular_alpha_lambda": PaperClaim(
        "α < 1, λ > 0, between the end points (irregular flow)", f"{SEED}, Sec. 4 (Fig. 3b, 3c)",
        f"mean fitted α < 1 and mean λ > {LAMBDA_POSITIVE:g} over the runs of that c (λ counts as > 0 above "
        f"{LAMBDA_POSITIVE:g}: the fits of runs that empty sit at the fitter's bound 0)"),
    "alpha_blockade": PaperValue(fractional.BLOCKADE_ALPHA, "1", f"{SEED}, Sec. 4 (blockade, Fig. 3d)",
                                 tolerance=ALPHA_TOLERANCE, reason=ALPHA_TOLERANCE_REASON),
    "lambda_blockade": PaperValue(fractional.BLOCKADE_LAMBDA, "1", f"{SEED}, Sec. 4 (blockade, Fig. 3d)",
                                  tolerance=LAMBDA_TOLERANCE, reason=LAMBDA_TOLERANCE_REASON),
    "blockade_bracket": PaperRange(0.25, 1.0, "c/c_max", f"{SEED}, Sec. 4 (0.25 c_max empties in 31.31 s, "
                                   "Fig. 3c; c_max blocks, Fig. 3d)",
                                   reason="ours: the middle of our bracket (largest c at which every seed "
                                          "emptied, smallest c above it at which every seed blocked)"),
    "blockade_at_cmax": PaperClaim("wet peas at c_max block: an arch at the bottom of the hopper",
                                   f"{SEED}, Sec. 2 (experiment) and Sec. 4 (DEM, Fig. 3d)",
                                   "every run at c = c_max blocked"),
    "early_warning": PaperClaim(
        "fitting the early outflow with the fractional model tells how close the silo is to blockade",
        f"{SEED}, Sec. 5 (conclusions: 'on the basis of values for α and λ we can predict how close to the "
        "blockade of the outflow we are')",
        "a rule fixed on the runs of the lower half of the seeds (fit, window of 20/30/50 % of the dry T, "
        "threshold) predicts the blockade of the held-out runs more often correctly than both 'never blocks' and "
        "a plain flow-rate-drop rule, each difference significant (exact McNemar p < 0.05)"),
}

#: c/c_max of the paper's intermediate (irregular-flow) cases and their PAPER keys
#: (seed 000, Fig. 3b and 3c)
PAPER_WET_CASES = ((0.1, "T_at_0.1_cmax"), (0.25, "T_at_0.25_cmax"))
#: c/c_max of the paper's blockade case (c = c_max, Fig. 3d)
C_MAX = PAPER["blockade_bracket"].hi

HEADLINES = (
    Headline("emptying_time_s", "emptying time T_d", "s"),
    Headline("flow_rate_kg_per_s", "mass flow rate", "kg/s"),
    Headline("alpha", "fractional order alpha (fit)", "1"),
)

#: the keys of every case listed in summary.json's ``cases``
CASE_KEYS = ("c_over_cmax", "seed", "blocked", "emptying_time_s", "alpha", "lam", "alpha_se", "lam_se",
             "height_emptying_time_s", "record", "regime", "record_length_s", "discharged_fraction",
             "n_grains", "arch_ids", "cpu_time_s", "particle_steps_per_s", "silo_depth_m", "state_id",
             "beverloo_C", "alpha_mass_height", "lam_mass_height", "flow_rate_kg_per_s", "outcome",
             # issue 17: the readings, the free surface, the box, the bridges, the wall load
             "level", "variant", "bed_datum", "bed_top_m", "gate", "gate_speed_m_s", "front_back_bridges",
             "bridge_surface_tension_N_per_m", "surface_tension_N_per_m", "last_grain_time_s",
             "free_surface_emptying_time_s", "alpha_free_surface", "alpha_free_surface_se", "lam_free_surface",
             "lam_free_surface_se", "alpha_mass_height_se", "lam_mass_height_se", "readings_by_time",
             "bottom_load_fraction", "front_back_load_fraction", "walls_total_load_fraction", "blocked_window_s")


# --------------------------------------------------------------------------------------
# pure functions
# --------------------------------------------------------------------------------------
def is_dry(case) -> bool:
    """A dry run: no capillary cohesion (c = 0)."""
    return case["c_over_cmax"] <= 0.0


def discharge_curve(exit_time, exit_mass, t_open, t_end, n=N_FIT_SAMPLES * 2):
    """Discharged mass on a uniform grid.

    Parameters
    ----------
    exit_time, exit_mass : array [s], [kg]
        Time each grain left and its mass.
    t_open : float [s]
        Opening time of the outlet.
    t_end : float [s]
        End of the record, counted from the opening.
    n : int
        Grid points.

    Returns
    -------
    t : array [s]   uniform grid on [0, t_end].
    m : array [kg]  mass discharged up to t (right-continuous step function).
    """
    te, me = discharge.cumulative_discharge(exit_time, exit_mass, t_open)
    t = np.linspace(0.0, float(t_end), int(n))
    k = np.searchsorted(te, t, side="right") - 1
    return t, me[np.clip(k, 0, len(me) - 1)]


def bed_height(mass_discharged, bed_mass, bed_height_m, cross_section):
    """Equivalent bed height h [m] from the discharged mass [kg] (see module notes)."""
    return discharge.bed_height_from_mass(bed_mass - np.asarray(mass_discharged, float),
                                          bed_mass, bed_height_m, cross_section)


def height_emptying_time(t, h, h_bed, fraction=H_EMPTY_FRACTION):
    """First time [s] with h ≤ ``fraction`` h_bed [m]; NaN if never."""
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    k = np.nonzero(h <= fraction * h_bed)[0]
    return float(t[k[0]]) if k.size else float("nan")


def record_kind(emptying_time_s, blocked):
    """'complete' when T_d exists, else 'blocked' (flow stopped) or 'truncated'."""
    if emptying_time_s is not None and math.isfinite(emptying_time_s):
        return "complete"
    return "blocked" if blocked else "truncated"


def outcome(kind, mass_left_fraction, holdup_max=HOLDUP_MAX_FRACTION):
    """Outcome of a run: 'emptied' (T_d reached), 'emptied_holdup' (the flow stopped
    with at most ``holdup_max`` of the bed left — wet grains stuck to the walls, not an
    arch), 'blocked' (stopped with more left) or 'truncated' (still flowing at the cap)."""
    if kind == "complete":
        return "emptied"
    if kind == "blocked":
        return "emptied_holdup" if mass_left_fraction <= holdup_max else "blocked"
    return "truncated"


def fit_record(t, h, kind, T=None):
    """Fractional-oscillator fit of one h(t) record [s], [m] of the given kind.

    A complete record is fitted on t ≤ T (T = T_d, held fixed); blocked and truncated
    records use the options of :func:`analysis.fractional.fit_oscillator`.  Returns the
    :class:`~analysis.fractional.OscillatorFit` or None when the fit fails.
    """
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    try:
        if kind == "complete":
            sel = t <= T * (1 + 1e-12)
            return fractional.fit_oscillator(t[sel], h[sel], T=T, h_bed=float(h[0]), record="complete")
        if kind == "blocked":
            return fractional.fit_oscillator(t, h, h_bed=float(h[0]), record="blocked")
        return fractional.fit_oscillator(t, h, h_bed=float(h[0]), record="truncated")
    except (ValueError, RuntimeError, np.linalg.LinAlgError):
        return None


def fitted_curve(alpha, lam, record, h_bed_fit_over_h0=1.0, h_plateau_over_h0=0.0, n=300):
    """The fitted oscillator h(t*)/h0 on t* = t/T ∈ [0, 1] from a case's fit numbers.

    A blocked record's curve runs from h_bed to its plateau; the others from h_bed to 0.
    Returns (t_star, h_over_h0) or None when α or λ is missing.
    """
    if alpha is None or lam is None or not (math.isfinite(alpha) and math.isfinite(lam)):
        return None
    tf, hf = fractional.solve_oscillator(min(max(alpha, 1e-3), 1.0), max(lam, 0.0), n, T=1.0, h_bed=1.0)
    hp = h_plateau_over_h0 if record == "blocked" else 0.0
    return tf, hp + (h_bed_fit_over_h0 - hp) * hf


def early_warning(t, h, t_end, fractions=EARLY_FRACTIONS):
    """Refit the first ``fractions`` of a record (as truncated records) and label each
    with :func:`analysis.fractional.blockade_proximity`.

    Returns a list of dicts {fraction, alpha, lam, proximity, proximity_se, regime}
    (regime None when the fit fails; "blockade" with a note when nothing has left yet).
    """
    out = []
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    for f in fractions:
        sel = t <= f * t_end
        item = dict(fraction=f, alpha=None, lam=None, proximity=None, proximity_se=None, regime=None,
                    note="")
        if sel.sum() >= 5 and h[sel][-1] >= h[0]:
            # nothing has left yet: no fit possible; an outlet that has not flowed at all
            # is labelled blockade (the outcome it predicts trivially)
            item.update(regime="blockade", note="no outflow in the partial record")
        elif sel.sum() >= 5:
            fit = fit_record(t[sel], h[sel], "truncated")
            if fit is not None and math.isfinite(fit.alpha) and math.isfinite(fit.lam):
                p = _proximity(fit)
                item.update(alpha=fit.alpha, lam=fit.lam, proximity=p.value, proximity_se=p.se,
                            regime=p.regime)
        out.append(item)
    return out


def _finite_or(x, default=0.0):
    return float(x) if x is not None and math.isfinite(x) else default


def _proximity(fit):
    return fractional.blockade_proximity(min(max(fit.alpha, 1e-3), 1.0), max(fit.lam, 0.0),
                                         _finite_or(fit.alpha_se), _finite_or(fit.lam_se),
                                         max(-1.0, min(1.0, _finite_or(fit.corr_alpha_lam))))


def hits_and_misses(cases):
    """Early-warning table: per fraction, how often the partial-record regime says
    "blockade" exactly when the run blocked (hit), and how often it equals the regime
    of the full-record fit.  Runs with no outflow at all in the partial record
    (immediate arches) are counted apart (``no_outflow_yet``): they do not test the fit."""
    table = []
    for f in EARLY_FRACTIONS:
        hit = miss = agree = n_full = trivial = 0
        for c in cases:
            if is_dry(c):
                continue
            ew = [e for e in c["early_warning"] if e["fraction"] == f]
            if ew and ew[0].get("note"):
                trivial += 1        # nothing left yet: not a test of the fit
                continue
            if not ew or ew[0]["regime"] is None:
                miss += 1
                continue
            predicted_block = ew[0]["regime"] == "blockade"
            if predicted_block == bool(c["blocked"]):
                hit += 1
            else:
                miss += 1
            if c.get("regime") is not None:
                n_full += 1
                agree += ew[0]["regime"] == c["regime"]
        table.append(dict(fraction=f, hits=hit, misses=miss, agrees_with_full_fit=agree,
                          n_with_full_fit=n_full, no_outflow_yet=trivial))
    return table


def blockade_threshold(cases):
    """Bracket of the blockade threshold in c/c_max from a set of runs.

    Returns ``(lo, hi)``: ``lo`` the largest c at which every run emptied (dry
    included), ``hi`` the smallest c above ``lo`` at which every run blocked; either is
    None when no such c exists; None when there are no cases.  Cases in between
    (mixed outcomes) lie inside the bracket.
    """
    by_c = {}
    for c in cases:
        by_c.setdefault(float(c["c_over_cmax"]), []).append(c)
    if not by_c:
        return None
    emptied = [c for c, sel in by_c.items() if all(x["emptying_time_s"] is not None for x in sel)]
    lo = max(emptied) if emptied else None
    blocked = [c for c, sel in by_c.items() if all(x["blocked"] for x in sel) and (lo is None or c > lo)]
    hi = min(blocked) if blocked else None
    return lo, hi


# --------------------------------------------------------------------------------------
# h(t) as a camera sees it: the free surface
# --------------------------------------------------------------------------------------
def free_surface_profile(x, z_top, edges, top_k=FREE_SURFACE_TOP_K):
    """Top of the bed [m] in each x-bin, as a camera through the front wall sees it.

    Parameters
    ----------
    x : array [m]        centre x of each grain in the silo (above the outlet plane).
    z_top : array [m]    its top, centre z + radius.
    edges : array [m]    bin edges across the width, increasing (n_bins + 1 values).
    top_k : int          how many of the highest grains of a bin the statistic uses.

    Returns
    -------
    array (n_bins,) [m]: per bin, the median of the tops of its ``top_k`` highest grains
    (of all of them when it holds fewer); NaN for a bin without grains.

    Notes
    -----
    The median of the three highest tops ignores one grain bouncing above the surface
    or caught on a wall, while a surface layer of a 1.4 d bin in a 2.4 d deep box holds
    about three grains.  A grain on a bin edge counts in the bin to its right (the last
    edge closes the last bin).
    """
    x = np.asarray(x, float).ravel()
    z = np.asarray(z_top, float).ravel()
    e = np.asarray(edges, float).ravel()
    if x.shape != z.shape:
        raise ValueError(f"z_top: {z.size} values for {x.size} grain positions x")
    if e.size < 2 or np.any(np.diff(e) <= 0) or not np.all(np.isfinite(e)):
        raise ValueError("edges: need at least 2 finite, strictly increasing bin edges")
    if not (isinstance(top_k, (int, np.integer)) and top_k >= 1):
        raise ValueError(f"top_k: must be an integer >= 1, got {top_k!r}")
    nb = e.size - 1
    k = np.searchsorted(e, x, side="right") - 1
    k[x == e[-1]] = nb - 1
    out = np.full(nb, np.nan)
    for b in range(nb):
        tops = z[k == b]
        if tops.size:
            out[b] = float(np.median(np.sort(tops)[-int(top_k):]))
    return out


def free_surface_height(profile):
    """Bed height [m] a camera sees at each sample: the mean of the bin tops
    (:func:`free_surface_profile`) over the bins that hold grains, 0 when none does (the
    silo is empty).  ``profile``: (n_samples, n_bins) or (n_bins,) [m]."""
    a = np.asarray(profile, float)
    one = a.ndim == 1
    a = np.atleast_2d(a)
    filled = np.isfinite(a)
    n = filled.sum(axis=1)
    total = np.where(filled, a, 0.0).sum(axis=1)
    h = np.where(n > 0, total / np.maximum(n, 1), 0.0)
    return float(h[0]) if one else h


def sampled_record_since(t_samples, values, t_open):
    """A sampled series as a function of the time since the opening: (t [s], v) with
    t = 0 first, its value the last sample at or before the opening (the bed at rest),
    then every sample after it."""
    t = np.asarray(t_samples, float)
    v = np.asarray(values, float)
    if t.shape != v.shape:
        raise ValueError(f"values: {v.size} values for {t.size} sample times")
    before = np.nonzero(t <= t_open + 1e-12)[0]
    if not before.size:
        raise ValueError("t_samples: no sample at or before the opening")
    after = t > t_open + 1e-12
    return np.r_[0.0, t[after] - t_open], np.r_[v[before[-1]], v[after]]


def first_time_below(t, h, level):
    """First time [s] at which h ≤ ``level`` [m]; None if never."""
    k = np.nonzero(np.asarray(h, float) <= level)[0]
    return float(np.asarray(t, float)[k[0]]) if k.size else None


def fit_on_grid(t, h, T, n_samples=N_FIT_SAMPLES, h0=None):
    """Fractional-oscillator fit of a record h(t) [m] as a complete record of emptying
    time T [s] (held fixed): h is interpolated linearly onto ``n_samples`` uniform times
    on [0, T] (h(0) = ``h0`` when given).  Returns the fit or None (no T, too few
    samples, fit failure)."""
    if T is None or not (math.isfinite(T) and T > 0):
        return None
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    if np.count_nonzero(t <= T) < 4:
        return None
    grid = np.linspace(0.0, T, int(n_samples))
    hg = np.interp(grid, t, h)
    if h0 is not None:
        hg[0] = h0
    if not hg[0] > 0:
        return None
    return fit_record(grid, hg, "complete", T=T)


# --------------------------------------------------------------------------------------
# the readings of the paper's ambiguities (dry case)
# --------------------------------------------------------------------------------------
#: the two readings of "total duration time of emptying" (seed 000, Sec. 2)
EMPTYING_TIME_READINGS = {
    "mass_99": "time until 99 % of the bed mass has crossed the outlet plane",
    "last_grain": "time the last grain crossed the outlet plane (= the camera's free surface at h ≤ 1 % of "
                  "h_bed: any grain left in the silo stands ≥ 3.3 mm > 1 % of 0.21 m high)",
}
EMPTYING_TIME_SHORT = {"mass_99": "99 % of the mass out", "last_grain": "the last grain out"}
#: the paper's most likely reading, and why (headline row of the readings)
MOST_LIKELY_READING = dict(bed_datum="outlet_plane", gate="sliding", gate_speed_m_s=DEFAULT_GATE_SPEED_M_S,
                           emptying_time="last_grain")
MOST_LIKELY_WHY = (
    "bed from the outlet plane: eq. (2) sets h(T) = 0 at the total emptying time T, so h is counted from the "
    "outlet (counted from the hopper top, h would reach 0 with the hopper still full); a sliding gate: an "
    "experimental silo filled behind a gate is opened by pulling it, not by a lid that vanishes (0.3 m/s, a "
    "hand pull, bracket 0.2-0.5 m/s); total duration = the last grain: the paper's 'total duration time of "
    "emptying' is read from camera images, which end when no grain is seen")
BED_DATUMS_ORDER = ("outlet_plane", "hopper_top")
#: fields that define a reading of the dry case (the rest of the setting is the level's)
READING_FIELDS = ("bed_datum", "gate", "gate_speed_m_s")
#: fields the thin-box check varies (wet)
WET_BOX_FIELDS = ("silo_depth_m", "front_back_bridges")
#: fields of the calibrated-bridge reading (wet)
CALIBRATION_FIELDS = ("bridge_surface_tension_N_per_m",)
#: fields never counted as a variant of a level's setting (row-by-row choices of every table)
ROW_FIELDS = ("seed", "cohesion_over_cmax", "bed_height_m")


def reading_key(case) -> tuple:
    """(bed_datum, gate, gate speed or None) of a case."""
    return (case["bed_datum"], case["gate"], case["gate_speed_m_s"] if case["gate"] == "sliding" else None)


def reading_label(key) -> str:
    datum, gate, speed = key
    where = "bed from the outlet plane" if datum == "outlet_plane" else "bed from the hopper top"
    how = "lid removed at once" if gate == "instant" else f"gate sliding at {speed:g} m/s"
    return f"{where}, {how}"


def is_most_likely(key, emptying_time) -> bool:
    m = MOST_LIKELY_READING
    return (key == (m["bed_datum"], m["gate"], m["gate_speed_m_s"] if m["gate"] == "sliding" else None)
            and emptying_time == m["emptying_time"])


def _mean_se(values, fit_se=None):
    """(mean, standard error of the mean over the runs, mean formal fit SE) of the
    finite values; the SE over runs is std/√n (None for one run)."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if not v.size:
        return None, None, None
    se_runs = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else None
    fse = None
    if fit_se is not None:
        f = np.array([x for x in fit_se if x is not None and math.isfinite(x)], float)
        fse = float(f.mean()) if f.size else None
    return float(v.mean()), se_runs, fse


def dry_readings(cases) -> list:
    """The dry case under every reading present in ``cases`` (the summary's ``readings``):
    one entry per (bed datum, gate, emptying-time definition) with the mean emptying
    time, its spread over seeds, and α, λ fitted on the free-surface h and on h ∝ M
    (mean over runs, standard error over runs, mean formal fit SE)."""
    groups = {}
    for c in cases:
        if is_dry(c) and "readings_by_time" in c and set(dict(c.get("variant") or [])) <= set(READING_FIELDS):
            groups.setdefault(reading_key(c), []).append(c)
    out = []
    for key in sorted(groups, key=lambda k: (k[0] != "outlet_plane", k[1] != "instant", k[2] or 0.0)):
        sel = groups[key]
        for tdef in EMPTYING_TIME_READINGS:
            times = [c["readings_by_time"][tdef]["emptying_time_s"] for c in sel]
            T, T_se, _ = _mean_se(times)
            finite = [x for x in times if x is not None]
            entry = dict(bed_datum=key[0], gate=key[1], gate_speed_m_s=key[2], emptying_time_definition=tdef,
                         emptying_time_meaning=EMPTYING_TIME_READINGS[tdef], label=reading_label(key),
                         n_runs=len(sel), n_with_time=len(finite), seeds=sorted(c["seed"] for c in sel),
                         bed_top_m=sel[0]["bed_top_m"], emptying_time_s=T,
                         emptying_time_sd_s=float(np.std(finite, ddof=1)) if len(finite) > 1 else None,
                         emptying_time_se_s=T_se, most_likely=is_most_likely(key, tdef))
            for h in ("free_surface", "mass"):
                for q in ("alpha", "lam"):
                    m, se, fse = _mean_se([c["readings_by_time"][tdef][f"{h}_{q}"] for c in sel],
                                          [c["readings_by_time"][tdef][f"{h}_{q}_se"] for c in sel])
                    entry[f"{q}_{h}"] = m
                    entry[f"{q}_{h}_se"] = se
                    entry[f"{q}_{h}_fit_se"] = fse
            out.append(entry)
    return out


# --------------------------------------------------------------------------------------
# Beverloo with the hopper (Rose–Tanaka)
# --------------------------------------------------------------------------------------
#: Rose & Tanaka's exponent (Rose & Tanaka 1956, The Engineer 202:465; as given by
#: Nedderman 1992, "Statics and kinematics of granular materials", CUP, Sec. 10.5)
ROSE_TANAKA_EXPONENT = -0.35
#: the angle of the stagnant-zone boundary of a flat-bottomed bin with the horizontal:
#: Rose–Tanaka's β_d; 45–60° brackets the usual values (our bracket, not measured here)
STAGNANT_ZONE_ANGLES_DEG = (45.0, 60.0)
#: the slot Beverloo coefficient taken for the estimate: "of order 1" (our assumption;
#: the experiment's T_d implies 0.85 for a flat slot, analysis.discharge)
BEVERLOO_SLOT_C = 1.0
BEVERLOO_K = 1.5


def rose_tanaka_hopper_factor(hopper_half_angle_deg, stagnant_zone_angle_deg):
    """Rose–Tanaka factor F [-] by which a hopper raises the flat-bottom discharge rate.

    Parameters
    ----------
    hopper_half_angle_deg : float [deg]   hopper wall angle θ from the vertical, 0 < θ < 90.
    stagnant_zone_angle_deg : float [deg] angle β_d of the stagnant-zone boundary of a
        flat-bottomed bin with the horizontal, 0 < β_d < 90.

    Returns
    -------
    F = (tan θ tan β_d)^(-0.35) for θ < 90° − β_d (the hopper is steeper than the
    stagnant zone it replaces), else 1 (the flat-bottom rate).

    Notes
    -----
    Rose & Tanaka (1956), The Engineer 202:465-469, in the form given by Nedderman
    (1992), Sec. 10.5: W_hopper = W_Beverloo(flat) × F(θ, β_d).  Written for conical
    hoppers and circular orifices; applied here to a wedge hopper over a slot (an
    assumption, stated in docs/pea_silo.md).  F is continuous at θ = 90° − β_d.
    """
    th, bd = float(hopper_half_angle_deg), float(stagnant_zone_angle_deg)
    if not (math.isfinite(th) and 0.0 < th < 90.0):
        raise ValueError(f"hopper_half_angle_deg: must be in (0, 90) degrees, got {hopper_half_angle_deg!r}")
    if not (math.isfinite(bd) and 0.0 < bd < 90.0):
        raise ValueError(f"stagnant_zone_angle_deg: must be in (0, 90) degrees, got {stagnant_zone_angle_deg!r}")
    if th >= 90.0 - bd:
        return 1.0
    return float((math.tan(math.radians(th)) * math.tan(math.radians(bd))) ** ROSE_TANAKA_EXPONENT)


def beverloo_hopper_slot_emptying_time(cross_section_m2, slot_width_m, grain_diameter_m, hopper_half_angle_deg,
                                       stagnant_zone_angle_deg, C=BEVERLOO_SLOT_C, k=BEVERLOO_K, g=GRAVITY):
    """Emptying time [s] of a bed of x–z cross-section A [m^2] through a slot of width b
    [m] under a hopper, at the Beverloo slot rate times the Rose–Tanaka factor:

        T = A / (C F √g (b − k d)^{3/2})

    (the slot form W = C ρ_B √g (b − k d)^{3/2} L of :func:`analysis.discharge.beverloo_slot_flow_rate`
    times F of :func:`rose_tanaka_hopper_factor`; ρ_B and the slot length L cancel)."""
    for name, v in (("cross_section_m2", cross_section_m2), ("slot_width_m", slot_width_m),
                    ("grain_diameter_m", grain_diameter_m), ("C", C), ("g", g)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
    b_eff = slot_width_m - k * grain_diameter_m
    if not b_eff > 0:
        raise ValueError(f"slot_width_m: {slot_width_m} m does not exceed k d = {k * grain_diameter_m:.4g} m")
    F = rose_tanaka_hopper_factor(hopper_half_angle_deg, stagnant_zone_angle_deg)
    return float(cross_section_m2 / (C * F * math.sqrt(g) * b_eff ** 1.5))


def beverloo_hopper_check(p, dem_times=None) -> dict:
    """The Beverloo + Rose–Tanaka estimate of the dry emptying time for the geometry of
    ``p`` (a :class:`PeaSiloParams`: its bed, hopper and slot), with the bracket of
    stagnant-zone angles; the coefficient C each measured time implies (flat slot, and
    divided by F: the flat-slot C a hopper-corrected Beverloo needs).

    ``dem_times``: {name: T [s]} of measured times (ours, the paper's) to compare."""
    A = p.bed_cross_section_m2()
    th = p.hopper_half_angle_deg
    Fs = [rose_tanaka_hopper_factor(th, b) for b in STAGNANT_ZONE_ANGLES_DEG]
    Ts = [beverloo_hopper_slot_emptying_time(A, p.outlet_width_m, p.grain_diameter_m, th, b)
          for b in STAGNANT_ZONE_ANGLES_DEG]
    b_eff = p.outlet_width_m - BEVERLOO_K * p.grain_diameter_m
    T_flat = A / (BEVERLOO_SLOT_C * math.sqrt(GRAVITY) * b_eff ** 1.5)
    out = dict(bed_datum=p.bed_datum, bed_top_m=p.bed_top_m, cross_section_m2=A, hopper_half_angle_deg=th,
               stagnant_zone_angles_deg=list(STAGNANT_ZONE_ANGLES_DEG), hopper_factors=Fs, C=BEVERLOO_SLOT_C,
               k=BEVERLOO_K, flat_slot_time_s=T_flat, hopper_time_range_s=[min(Ts), max(Ts)], implied={})
    for name, T in (dem_times or {}).items():
        if T is None or not (math.isfinite(T) and T > 0):
            continue
        C_flat = discharge.beverloo_slot_discharge_coefficient(T, A, p.outlet_width_m, p.grain_diameter_m,
                                                               k=BEVERLOO_K, g=GRAVITY)
        out["implied"][name] = dict(emptying_time_s=T, C_flat_slot=C_flat,
                                    C_with_hopper_factor=[C_flat / F for F in Fs])
    return out


# --------------------------------------------------------------------------------------
# the early-warning test (fixed on a training half split by seed, scored once)
# --------------------------------------------------------------------------------------
#: windows of the early record, as fractions of the expected dry emptying time
EARLY_WINDOW_FRACTIONS = (0.2, 0.3, 0.5)
#: h(t) readings the rule may fit
EARLY_HEIGHTS = ("free_surface", "mass")
#: what the rule thresholds: the blockade proximity p of the fit, 1 − α, λ (larger = closer to blockade)
EARLY_SCORES = ("proximity", "one_minus_alpha", "lambda")
MIN_SPLIT_RECORDS = 10         # fewest labelled records on either side of the split
EARLY_RECORD_DT_S = 0.0025     # grid of the stored early record
EARLY_RECORD_MAX_S = 1.0       # length of the stored early record (0.5 × the dry time is < 0.25 s)
EARLY_FIT_N = 200              # model steps of an early-window fit (dense solver; the window is short)
CI_LEVEL = 0.95


def clopper_pearson_interval(k, n, level=CI_LEVEL):
    """Exact (Clopper–Pearson) binomial interval [lo, hi] for k successes in n trials.

    lo = B⁻¹(a/2; k, n − k + 1) (0 for k = 0), hi = B⁻¹(1 − a/2; k + 1, n − k) (1 for
    k = n), a = 1 − level, B⁻¹ the beta quantile (Clopper & Pearson 1934, Biometrika 26:404).
    """
    k, n = _check_counts(k, n)
    if not (0.0 < level < 1.0):
        raise ValueError(f"level: must be in (0, 1), got {level!r}")
    import scipy.stats
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(scipy.stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(scipy.stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return [lo, hi]


def wilson_interval(k, n, level=CI_LEVEL):
    """Wilson score interval [lo, hi] for k successes in n trials (Wilson 1927, JASA 22:209):
    (p + z²/2n ± z √(p(1−p)/n + z²/4n²)) / (1 + z²/n), z the normal quantile."""
    k, n = _check_counts(k, n)
    import scipy.stats
    z = float(scipy.stats.norm.ppf(0.5 + level / 2))
    ph = k / n
    den = 1 + z * z / n
    centre = (ph + z * z / (2 * n)) / den
    half = z * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / den
    return [max(0.0, centre - half), min(1.0, centre + half)]


def mcnemar_exact_p(b, c):
    """Two-sided exact McNemar p-value for paired predictions: ``b`` records only the
    first rule got right, ``c`` only the second: p = min(1, 2 P[X ≤ min(b, c)]),
    X ~ Binomial(b + c, 1/2); 1 when b + c = 0."""
    b, c = int(b), int(c)
    if b < 0 or c < 0:
        raise ValueError(f"b: counts must be >= 0, got b={b}, c={c}")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2.0 ** n
    return float(min(1.0, 2 * tail))


def _check_counts(k, n):
    if isinstance(k, bool) or isinstance(n, bool) or int(k) != k or int(n) != n:
        raise ValueError(f"k: counts must be integers, got k={k!r}, n={n!r}")
    k, n = int(k), int(n)
    if n < 1 or not (0 <= k <= n):
        raise ValueError(f"n: need n >= 1 and 0 <= k <= n, got k={k}, n={n}")
    return k, n


def split_by_seed(records, min_each=MIN_SPLIT_RECORDS):
    """(train, test): the labelled records of the lower and the upper half of the sorted
    seeds (every record of a seed on the same side: runs of one seed share their fill).
    ValueError naming ``split`` when either side has fewer than ``min_each`` records."""
    seeds = sorted({r["seed"] for r in records})
    half = set(seeds[:len(seeds) // 2])
    train = [r for r in records if r["seed"] in half]
    test = [r for r in records if r["seed"] not in half]
    if len(train) < min_each or len(test) < min_each:
        raise ValueError(f"split: {len(train)} training and {len(test)} held-out records (seeds "
                         f"{sorted(half)} / {sorted(set(seeds) - half)}); the early-warning test needs at least "
                         f"{min_each} on either side")
    return train, test


def early_window_features(t, h, m, window_s, dry_rate_kg_per_s, t_record_s=None):
    """What the rules may use from the first ``window_s`` [s] of one record.

    t [s], h [m] (a reading of the bed height), m [kg] (discharged mass) on one grid
    from the opening.  Returns {"outflow" (kg in the window), "rate_drop" (1 − mean rate
    in the window / the dry rate), "alpha", "lam", "proximity" (None when the fit
    fails), "no_outflow" (bool)}.  ValueError naming ``window`` when the window is
    longer than the record (``t_record_s``, else the grid): the rule would see the outcome.
    """
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    m = np.asarray(m, float)
    end = float(t[-1]) if t_record_s is None else float(t_record_s)
    if not (math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window: must be a finite time > 0 s, got {window_s!r}")
    if window_s > end * (1 + 1e-9):
        raise ValueError(f"window: {window_s:.4g} s is longer than the run's record ({end:.4g} s)")
    sel = t <= window_s * (1 + 1e-12)
    out_mass = float(np.interp(window_s, t, m))
    feats = dict(outflow_kg=out_mass, rate_drop=1.0 - (out_mass / window_s) / dry_rate_kg_per_s,
                 alpha=None, lam=None, proximity=None, no_outflow=bool(out_mass <= 0.0))
    if feats["no_outflow"] or sel.sum() < 5:
        return feats
    try:
        fit = fractional.fit_oscillator(t[sel], h[sel], h_bed=float(h[0]), record="truncated", n=EARLY_FIT_N)
    except (ValueError, RuntimeError, np.linalg.LinAlgError):
        fit = None
    if fit is not None and math.isfinite(fit.alpha) and math.isfinite(fit.lam):
        feats.update(alpha=float(fit.alpha), lam=float(fit.lam), proximity=_proximity(fit).value)
    return feats


def rule_score(feats, score):
    """The number a rule thresholds (larger = closer to blockade); +inf when nothing has
    left in the window (a silo that has not flowed is predicted blocked), NaN when the
    fit failed (predicted not blocked)."""
    if feats["no_outflow"]:
        return math.inf
    if score == "rate_drop":
        return float(feats["rate_drop"])
    v = {"proximity": feats["proximity"], "one_minus_alpha": None if feats["alpha"] is None else 1 - feats["alpha"],
         "lambda": feats["lam"]}[score]
    return math.nan if v is None else float(v)


def best_threshold(scores, labels):
    """Threshold θ (predict blockade when score > θ) with the most correct training
    predictions; ties go to the better balanced accuracy, then to the lower θ.  NaN
    scores predict "no blockade".  Returns (θ, n_correct)."""
    s = np.asarray(scores, float)
    y = np.asarray(labels, bool)
    finite = np.unique(s[np.isfinite(s)])
    cands = [-math.inf] + [float(0.5 * (a + b)) for a, b in zip(finite[:-1], finite[1:])]
    if finite.size:
        cands += [float(finite[0]) - 1e-12, float(finite[-1])]
    cands.append(math.inf)          # predict "no blockade" for every record
    best = None
    for th in sorted(set(cands)):
        pred = np.where(np.isnan(s), False, s > th)
        correct = int(np.sum(pred == y))
        tpr = pred[y].mean() if y.any() else 0.0
        tnr = (~pred[~y]).mean() if (~y).any() else 0.0
        key = (correct, 0.5 * (tpr + tnr), -th)
        if best is None or key > best[0]:
            best = (key, th)
    return best[1], best[0][0]


def _predict(scores, th):
    s = np.asarray(scores, float)
    return np.where(np.isnan(s), False, s > th)


def _scores(pred, labels):
    pred = np.asarray(pred, bool)
    y = np.asarray(labels, bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    hits, fa = int(np.sum(pred & y)), int(np.sum(pred & ~y))
    correct = int(np.sum(pred == y))
    return dict(n=int(y.size), n_blocked=n_pos, n_not_blocked=n_neg, hits=hits, false_alarms=fa,
                hit_rate=hits / n_pos if n_pos else None,
                hit_rate_ci95=clopper_pearson_interval(hits, n_pos) if n_pos else None,
                false_alarm_rate=fa / n_neg if n_neg else None,
                false_alarm_rate_ci95=clopper_pearson_interval(fa, n_neg) if n_neg else None,
                accuracy=correct / y.size if y.size else None,
                accuracy_ci95=clopper_pearson_interval(correct, int(y.size)) if y.size else None)


def early_warning_test(records, min_each=MIN_SPLIT_RECORDS):
    """The early-warning test of seed 000's conclusion (Sec. 5: "on the basis of values
    for α and λ we can predict how close to the blockade of the outflow we are").

    ``records``: one dict per wet run with ``seed``, ``blocked`` (bool: the label) and
    ``features`` {(height, window fraction): :func:`early_window_features`}.

    The rule — which h(t) reading, which window (20/30/50 % of the expected dry time),
    which score (proximity, 1 − α, λ) and its threshold — is fixed on the training half
    (lower seeds, :func:`split_by_seed`) by the most correct predictions, then scored
    once on the held-out half against two baselines fixed the same way: "never blocks"
    and a plain flow-rate-drop rule (1 − mean rate in the window / the dry rate,
    threshold and window fitted on training).  Returns the summary key
    ``early_warning`` (counts, rates, 95 % Clopper–Pearson intervals, McNemar p against
    each baseline, the rule, a verdict sentence, and ``records``: per record its seed,
    c/c_max, side of the split, label, the rule's and the rate-drop rule's score [1] and
    prediction; a score is +inf when nothing left in the window, NaN when the fit failed).
    """
    train, test = split_by_seed(records, min_each)
    y_tr = [bool(r["blocked"]) for r in train]
    y_te = [bool(r["blocked"]) for r in test]
    best = None
    for height in EARLY_HEIGHTS:
        for frac in EARLY_WINDOW_FRACTIONS:
            for score in EARLY_SCORES:
                sc = [rule_score(r["features"][(height, frac)], score) for r in train]
                th, correct = best_threshold(sc, y_tr)
                if best is None or correct > best[0]:
                    best = (correct, dict(height=height, window_fraction=frac, score=score, threshold=th))
    rule = best[1]
    drop = None
    for frac in EARLY_WINDOW_FRACTIONS:
        sc = [rule_score(r["features"][(EARLY_HEIGHTS[0], frac)], "rate_drop") for r in train]
        th, correct = best_threshold(sc, y_tr)
        if drop is None or correct > drop[0]:
            drop = (correct, dict(window_fraction=frac, score="rate_drop", threshold=th))
    drop_rule = drop[1]

    def predict(r, spec, height):
        return rule_score(r["features"][(height, spec["window_fraction"])], spec["score"])

    p_rule = _predict([predict(r, rule, rule["height"]) for r in test], rule["threshold"])
    p_drop = _predict([predict(r, drop_rule, EARLY_HEIGHTS[0]) for r in test], drop_rule["threshold"])
    per_record = []
    for split, recs in (("train", train), ("test", test)):
        for r in recs:
            sr, sd = predict(r, rule, rule["height"]), predict(r, drop_rule, EARLY_HEIGHTS[0])
            per_record.append(dict(seed=r["seed"], c_over_cmax=r["c_over_cmax"], split=split,
                                   blocked=bool(r["blocked"]), rule_score=sr,
                                   rule_predicts_blocked=bool(_predict([sr], rule["threshold"])[0]),
                                   rate_drop_score=sd,
                                   rate_drop_predicts_blocked=bool(_predict([sd], drop_rule["threshold"])[0])))
    p_never = np.zeros(len(test), bool)
    y = np.asarray(y_te, bool)
    res = _scores(p_rule, y)
    base = {"always_no_blockade": _scores(p_never, y), "flow_rate_drop": _scores(p_drop, y)}
    vs = {}
    for name, pb in (("always_no_blockade", p_never), ("flow_rate_drop", p_drop)):
        b = int(np.sum((p_rule == y) & (pb != y)))
        c = int(np.sum((p_rule != y) & (pb == y)))
        vs[name] = dict(rule_only_right=b, baseline_only_right=c, mcnemar_p=mcnemar_exact_p(b, c))
    best_base = max(v["accuracy"] for v in base.values())
    skill = res["accuracy"] > best_base and all(v["mcnemar_p"] < 0.05 for v in vs.values())
    verdict = ("skill: the fitted rule beats both baselines on the held-out runs (McNemar p < 0.05)" if skill else
               f"no skill shown: held-out accuracy {res['accuracy']:.2f} against {best_base:.2f} for the better "
               f"baseline" + ("" if res["accuracy"] <= best_base else " (difference not significant)"))
    return dict(n_train=len(train), n_test=len(test), train_seeds=sorted({r["seed"] for r in train}),
                test_seeds=sorted({r["seed"] for r in test}), rule=rule, rule_train_correct=best[0],
                hit_rate=res["hit_rate"], false_alarm_rate=res["false_alarm_rate"], ci95=res["hit_rate_ci95"],
                false_alarm_ci95=res["false_alarm_rate_ci95"], accuracy=res["accuracy"],
                accuracy_ci95=res["accuracy_ci95"], test_counts=res,
                baseline_hit_rates={k: v["hit_rate"] for k, v in base.items()},
                baseline_accuracy={k: v["accuracy"] for k, v in base.items()}, baselines=base,
                flow_rate_drop_rule=drop_rule, against_baselines=vs, skill=bool(skill), verdict=verdict,
                interval="Clopper-Pearson exact, 95 %", records=per_record)


def early_warning_records(cases, dry_time_s, dry_rate_kg_per_s):
    """The labelled records of the early-warning test from the cases' stored early
    records: every wet case whose outcome is known (blocked, or emptied with or without
    hold-up; runs still flowing at the cap are left out), its features for every h(t)
    reading and window fraction × ``dry_time_s``.  Returns (records, n_left_out)."""
    out, left = [], 0
    for c in cases:
        if is_dry(c) or c.get("early_record") is None:
            continue
        if c["outcome"] == "truncated":
            left += 1
            continue
        er = c["early_record"]
        feats = {}
        for height in EARLY_HEIGHTS:
            h = er["h_" + height]
            if h is None:
                continue
            for frac in EARLY_WINDOW_FRACTIONS:
                feats[(height, frac)] = early_window_features(er["t"], h, er["m"], frac * dry_time_s,
                                                              dry_rate_kg_per_s, er["t_record_s"])
        if len(feats) < len(EARLY_HEIGHTS) * len(EARLY_WINDOW_FRACTIONS):
            left += 1
            continue
        out.append(dict(seed=c["seed"], c_over_cmax=c["c_over_cmax"], blocked=c["outcome"] == "blocked",
                        features=feats, state_id=c["state_id"]))
    return out, left


def early_record(t, m, h_mass, h_free_surface, t_record_s):
    """The first ``EARLY_RECORD_MAX_S`` of a run on a uniform grid of
    ``EARLY_RECORD_DT_S`` (what the early-warning test reads).

    t, m : discharged mass m [kg] at times t [s] since the opening.
    h_mass, h_free_surface : (t [s], h [m]) of h ∝ M and of the free surface (None: the
        run file has no free-surface series).
    Returns {t, m, h_mass, h_free_surface (or None), t_record_s} as lists."""
    end = min(EARLY_RECORD_MAX_S, float(t_record_s))
    grid = np.arange(0.0, end + 1e-12, EARLY_RECORD_DT_S)
    return dict(t=grid.tolist(), m=np.interp(grid, t, m).tolist(), h_mass=np.interp(grid, *h_mass).tolist(),
                h_free_surface=None if h_free_surface is None else np.interp(grid, *h_free_surface).tolist(),
                t_record_s=float(t_record_s))


# --------------------------------------------------------------------------------------
# the wet thin-box check
# --------------------------------------------------------------------------------------
def wet_box_table(cases) -> list:
    """The wet thin-box check: per (c/c_max, depth, front/back bridges) of the wet cases
    whose setting differs from the level's only in the box: runs, outcomes, mean
    emptying time of those that emptied, mean bottom load before opening."""
    groups = {}
    for c in cases:
        if is_dry(c) or not set(dict(c.get("variant") or [])) <= set(WET_BOX_FIELDS):
            continue
        groups.setdefault((c["c_over_cmax"], c["silo_depth_m"], bool(c["front_back_bridges"])), []).append(c)
    out = []
    for key in sorted(groups):
        sel = groups[key]
        done = [c["emptying_time_s"] for c in sel if c["emptying_time_s"] is not None]
        loads = [c["bottom_load_fraction"] for c in sel if c.get("bottom_load_fraction") is not None]
        out.append(dict(c_over_cmax=key[0], silo_depth_m=key[1], front_back_bridges=key[2], n_runs=len(sel),
                        seeds=sorted(c["seed"] for c in sel), n_blocked=sum(c["outcome"] == "blocked" for c in sel),
                        n_emptied=len(done), n_truncated=sum(c["outcome"] == "truncated" for c in sel),
                        emptying_time_s=float(np.mean(done)) if done else None,
                        bottom_load_fraction=float(np.mean(loads)) if loads else None,
                        blocked_window_s=max((c.get("blocked_window_s") or 0.0) for c in sel),
                        record_length_max_s=max(c["record_length_s"] for c in sel)))
    return out


def threshold_moved(base_bracket, variant_bracket, factor=2.0):
    """Did the blockade threshold move by ``factor`` or more?  Brackets (lo, hi) of
    c/c_max from :func:`blockade_threshold` (lo: every run emptied; hi: every run
    blocked; the threshold lies in (lo, hi]; None = not bracketed on that side).

    True when every pair of thresholds the two brackets allow differs by ``factor`` or
    more (the variant's lower bound ≥ factor × the base's upper bound, or the reverse);
    False when no pair does (each upper bound < factor × the other's lower bound); None
    otherwise — the brackets allow both a move of less and of more than ``factor``, or a
    bound needed for either answer is missing."""
    if base_bracket is None or variant_bracket is None:
        return None
    (blo, bhi), (vlo, vhi) = base_bracket, variant_bracket
    if vlo is not None and bhi is not None and vlo >= factor * bhi:
        return True
    if blo is not None and vhi is not None and blo >= factor * vhi:
        return True
    if None in (blo, bhi, vlo, vhi) or blo <= 0 or vlo <= 0:
        return None
    if vhi < factor * blo and bhi < factor * vlo:
        return False
    return None


# --------------------------------------------------------------------------------------
# one run
# --------------------------------------------------------------------------------------
def run_params(run) -> PeaSiloParams:
    """The parameter set of a run record."""
    return PeaSiloParams.from_stored(dict(run.params))


def _record_end(run, exit_t):
    """End [s, simulated time] of the discharge: end of the 'discharge' phase (run
    attrs), else the last sample or exit."""
    ends = [float(run.time[-1])] + ([float(np.max(exit_t))] if len(exit_t) else [])
    phases = run.attrs.get("phases", []) or []
    if isinstance(phases, str):
        phases = json.loads(phases)
    for ph in phases:
        if isinstance(ph, dict) and ph.get("name") == "discharge":
            ends.append(float(ph["t_end_s"]))
    return max(ends)


def height_record(run) -> dict:
    """The discharge of one run record on the grids the fits use.

    Returns a dict: ``params`` (:class:`PeaSiloParams`), ``bed_mass`` [kg], ``te``,
    ``me`` (cumulative discharge [s], [kg]), ``T_d`` [s] (NaN if not reached),
    ``kind`` (record kind), ``t_end`` [s] (T_d for a complete record, else the record
    length), ``t_record_end`` [s], ``t``, ``m``, ``h`` (uniform grid on [0, t_end]:
    time [s], discharged mass [kg], bed height [m]).
    """
    p = run_params(run)
    a = run.attrs
    bed_mass = float(a["bed_mass_kg"])
    t_open = float(a["outlet_open_time_s"])
    # m(t) counts a grain when it crossed the outlet plane (exit_cross_time, newer
    # files); older files only have the removal time 2 d below the outlet
    key = "exit_cross_time" if "exit_cross_time" in run.fields else "exit_time"
    exit_t = np.asarray(run.fields[key].data, float)
    exit_m = np.asarray(run.fields["exit_mass"].data, float)
    te, me = discharge.cumulative_discharge(exit_t, exit_m, t_open)
    T_d = discharge.emptying_time(te, me, bed_mass, EMPTY_FRACTION)
    t_rec_end = _record_end(run, exit_t) - t_open
    blocked = bool(a.get("blocked", False)) and not math.isfinite(T_d)
    kind = record_kind(T_d, blocked)
    t_end = T_d if kind == "complete" else t_rec_end
    t, m = discharge_curve(exit_t, exit_m, t_open, t_end)
    h = bed_height(m, bed_mass, p.bed_top_m, p.bed_cross_section_m2)
    return dict(params=p, bed_mass=bed_mass, exit_t=exit_t, exit_m=exit_m, t_open=t_open, te=te, me=me,
                T_d=T_d, kind=kind, t_end=t_end, t_record_end=t_rec_end, t=t, m=m, h=h)


def _nan_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


def variant_of(p, level) -> list:
    """[[field, value], ...] of the physics fields of ``p`` that differ from the level's
    setting (``seed``, ``cohesion_over_cmax`` and ``bed_height_m``, chosen row by row in
    every table, are not counted): [] for the level's own runs, e.g.
    [["gate", "sliding"]] for a reading of the dry case."""
    try:
        from silolib.params import params_for_level
        base = params_for_level(SCENARIO, level)
    except ValueError:
        base = PeaSiloParams()
    a, b = p.as_dict(), base.as_dict()
    return [[k, a[k]] for k in sorted(a) if k not in ROW_FIELDS and a[k] != b[k]]


def wall_loads(run, bed_mass_kg):
    """The walls' vertical load before the outlet opened, as fractions of the bed weight:
    (bottom = hopper walls + lid, front and back walls, every wall together), each the
    mean −F_z / (M g) of the samples in the last ``LOAD_WINDOW_S`` before the opening;
    falls back on the scene's instantaneous value; None for files without the lid force."""
    a = run.attrs
    t_open = float(a["outlet_open_time_s"])
    ts = run.time_series
    if "force_outlet_lid" not in ts:
        return None, None, None
    t = np.asarray(ts["time"].data, float)
    sel = (t <= t_open + 1e-12) & (t >= t_open - LOAD_WINDOW_S)
    weight = bed_mass_kg * GRAVITY
    if not sel.any():
        v = a.get("bottom_load_fraction_at_open")
        return (float(v) if v is not None else None), None, None

    def fz(name):
        return float(np.mean(np.asarray(ts[name].data, float)[sel, 2])) if name in ts else 0.0
    bottom = -(fz("force_bottom") + fz("force_outlet_lid")) / weight
    fb = -(fz("force_front") + fz("force_back")) / weight
    total = bottom + fb - (fz("force_wall_left") + fz("force_wall_right")) / weight
    return bottom, fb, total


def free_surface_of(run, t_open):
    """(t since opening [s], free-surface h [m]) of a run, or None for a file without the
    free-surface series."""
    ts = run.time_series
    if "free_surface_profile" not in ts:
        return None
    h = free_surface_height(np.asarray(ts["free_surface_profile"].data, float))
    return sampled_record_since(np.asarray(ts["time"].data, float), h, t_open)


def analyze_run(run) -> dict:
    """The numbers of one run record: one flat, JSON-safe dict (the keys of
    :data:`CASE_KEYS`, the headlines, the fits on the three readings of h(t), the
    emptying-time readings, the wall load before opening and the early record)."""
    r = height_record(run)
    p, a, bed_mass, te, me, kind = r["params"], run.attrs, r["bed_mass"], r["te"], r["me"], r["kind"]
    T_d, t, m, h, t_end = r["T_d"], r["t"], r["m"], r["h"], r["t_end"]
    h_top = p.bed_top_m
    t_full, m_full = discharge_curve(r["exit_t"], r["exit_m"], r["t_open"], r["t_record_end"],
                                     n=4 * N_FIT_SAMPLES)
    T_h = height_emptying_time(t_full, bed_height(m_full, bed_mass, h_top, p.bed_cross_section_m2), h_top)
    # second definition (sensitivity of the fit to the hopper): mass-proportional height
    h_mass = h_top * (1.0 - m / bed_mass)
    fit_mass = fit_record(t, h_mass, kind, T=T_d if kind == "complete" else None)
    beverloo_C = (discharge.beverloo_slot_discharge_coefficient(T_d, p.bed_cross_section_m2(), p.outlet_width_m,
                                                                p.grain_diameter_m)
                  if kind == "complete" and p.cohesion_over_cmax == 0 else None)
    try:
        rate = discharge.mass_flow_rate(te, me, bed_mass).rate_kg_per_s
    except ValueError:
        rate = float("nan")
    fit = fit_record(t, h, kind, T=T_d if kind == "complete" else None)
    result = outcome(kind, 1.0 - float(me[-1] / bed_mass))
    if result == "emptied_holdup":
        # the outflow ended (last grain out); the hold-up stays on the walls
        T_d = float(te[-1])
    blocked = result == "blocked"
    regime = _proximity(fit).regime if fit is not None else None
    arch = run.fields.get("arch_ids")
    # ---- the emptying-time readings: 99 % of the mass, the last grain ---------------
    all_out = float(me[-1]) >= bed_mass * (1 - 1e-9) and float(a.get("stop_empty_fraction", 0.995)) >= 1.0
    T_last = float(te[-1]) if all_out else None
    fs = free_surface_of(run, r["t_open"])
    T_fs = None
    if fs is not None:
        T_fs = first_time_below(fs[0], fs[1], H_EMPTY_FRACTION * fs[1][0])
    t_mass_full = (t_full, h_top * (1.0 - m_full / bed_mass))
    readings_by_time = {}
    for tdef, T in (("mass_99", r["T_d"] if kind == "complete" else None), ("last_grain", T_last)):
        entry = dict(emptying_time_s=_nan_none(T) if T is not None else None)
        f_fs = fit_on_grid(fs[0], fs[1], T) if (fs is not None and T is not None) else None
        f_m = fit_on_grid(*t_mass_full, T) if T is not None else None
        for q, f in (("free_surface", f_fs), ("mass", f_m)):
            entry[f"{q}_alpha"] = _nan_none(f.alpha) if f else None
            entry[f"{q}_alpha_se"] = _nan_none(f.alpha_se) if f else None
            entry[f"{q}_lam"] = _nan_none(f.lam) if f else None
            entry[f"{q}_lam_se"] = _nan_none(f.lam_se) if f else None
        readings_by_time[tdef] = entry
    bottom_load, fb_load, total_load = wall_loads(run, bed_mass)
    out = dict(state_id=run.state_id, c_over_cmax=p.cohesion_over_cmax, seed=p.seed,
               silo_depth_m=p.silo_depth_m, friction_wall=p.friction_wall,
               friction_grain=p.friction_grain, young_modulus_Pa=p.young_modulus_Pa,
               timestep_fraction=p.timestep_fraction, bed_height_m=p.bed_height_m,
               bed_datum=p.bed_datum, bed_top_m=h_top, gate=p.gate, gate_speed_m_s=p.gate_speed_m_s,
               front_back_bridges=bool(p.front_back_bridges),
               bridge_surface_tension_N_per_m=p.bridge_surface_tension_N_per_m,
               surface_tension_N_per_m=_nan_none(a.get("surface_tension_N_per_m")) if a.get(
                   "surface_tension_N_per_m") is not None else None,
               variant=variant_of(p, run.settings.get("level")),
               n_grains=int(a["n_grains_bed"]), bed_mass_kg=bed_mass, record=kind,
               blocked=blocked, outcome=result,
               emptying_time_s=T_d if result in ("emptied", "emptied_holdup") else None,
               height_emptying_time_s=T_h if math.isfinite(T_h) else None,
               last_grain_time_s=T_last, free_surface_emptying_time_s=T_fs,
               record_length_s=t_end, record_end_s=r["t_record_end"], discharged_fraction=float(me[-1] / bed_mass),
               flow_rate_kg_per_s=rate if math.isfinite(rate) else None,
               alpha=None, lam=None, alpha_se=None, lam_se=None, fit_T_s=None, fit_rms_m=None,
               fit_h_bed_m=None, fit_h_plateau_m=None,
               regime=regime, n_arch_grains=int(len(arch.data)) if arch is not None else None,
               arch_ids=[int(i) for i in arch.data] if blocked and arch is not None else [],
               cpu_time_s=float(a["cpu_time_s"]), particle_steps=int(a["particle_steps"]),
               particle_steps_per_s=float(a["particle_steps_per_s"]), level=run.settings.get("level"),
               blocked_window_s=a.get("blocked_window_s"), readings_by_time=readings_by_time,
               bottom_load_fraction=bottom_load, front_back_load_fraction=fb_load,
               walls_total_load_fraction=total_load)
    if fit is not None:
        out.update(alpha=_nan_none(fit.alpha), lam=_nan_none(fit.lam), alpha_se=_nan_none(fit.alpha_se),
                   lam_se=_nan_none(fit.lam_se), fit_T_s=_nan_none(fit.T), fit_rms_m=_nan_none(fit.residual_rms),
                   fit_h_bed_m=_nan_none(fit.h_bed), fit_h_plateau_m=_nan_none(fit.h_plateau))
    out.update(beverloo_C=beverloo_C,
               alpha_mass_height=_nan_none(fit_mass.alpha) if fit_mass else None,
               lam_mass_height=_nan_none(fit_mass.lam) if fit_mass else None,
               alpha_mass_height_se=_nan_none(fit_mass.alpha_se) if fit_mass else None,
               lam_mass_height_se=_nan_none(fit_mass.lam_se) if fit_mass else None)
    # the free-surface fit of the record as the fits above take it (T = T_d held fixed for a
    # complete record)
    f_fs = fit_on_grid(fs[0], fs[1], r["T_d"]) if (fs is not None and kind == "complete") else None
    out.update(alpha_free_surface=_nan_none(f_fs.alpha) if f_fs else None,
               alpha_free_surface_se=_nan_none(f_fs.alpha_se) if f_fs else None,
               lam_free_surface=_nan_none(f_fs.lam) if f_fs else None,
               lam_free_surface_se=_nan_none(f_fs.lam_se) if f_fs else None)
    out["early_warning"] = early_warning(t, h, t_end) if p.cohesion_over_cmax > 0 else []
    out["early_record"] = (early_record(t_full, m_full, t_mass_full, fs, r["t_record_end"])
                           if p.cohesion_over_cmax > 0 else None)
    return out


# --------------------------------------------------------------------------------------
# summary
# --------------------------------------------------------------------------------------
def _mean(values):
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _by_c(cases) -> dict:
    out = {}
    for c in cases:
        out.setdefault(c["c_over_cmax"], []).append(c)
    return out


def _dry_rows(cases) -> list:
    rows = []
    dry = [c for c in cases if is_dry(c) and c["emptying_time_s"] is not None]
    if not dry:
        return rows
    td = np.array([c["emptying_time_s"] for c in dry])
    mean = float(td.mean())
    spread = float(td.std(ddof=1)) if len(td) > 1 else 0.0
    rows.append(row("dry emptying time T_d (99 % of the mass) [s]", PAPER["T_d"], mean,
                    headline="dry_emptying_time",
                    ours_text=f"{mean:.3f} ± {spread:.3f} s ({len(td)} runs; ± = std over seeds)",
                    note=f"{100 * (mean / PAPER['T_d'].value - 1):+.1f} % against the experiment"))
    cs = [c["beverloo_C"] for c in dry if c.get("beverloo_C") is not None]
    if cs:
        paper_geometry = PeaSiloParams()      # the defaults are Fig. 1's silo and Fig. 2a's dry bed
        C_paper = discharge.beverloo_slot_discharge_coefficient(
            PAPER["T_d"].value, paper_geometry.bed_cross_section_m2(), paper_geometry.outlet_width_m,
            paper_geometry.grain_diameter_m)
        C_ours = float(np.mean(cs))
        rows.append(row(f"Beverloo slot coefficient C implied by T_d (k = 1.5; bed "
                        f"{paper_geometry.bed_height_m:g} m, W = {paper_geometry.silo_width_m:g} m) [1]",
                        None, C_ours, headline="beverloo_C",
                        note=f"diagnostic: the paper's T_d implies C = {C_paper:.3f} in the same geometry "
                             f"(ours {100 * (C_ours / C_paper - 1):+.0f} %); slot Beverloo C is of order 1"))
    return rows


def _wet_time_rows(cases, prefix="", label="") -> list:
    """Emptying time at the paper's intermediate cases; ``prefix``/``label`` name a
    variant set of runs (the thin-box check, the calibrated bridges)."""
    rows = []
    for c_rel, key in PAPER_WET_CASES:
        sel = [c for c in cases if abs(c["c_over_cmax"] - c_rel) < 1e-9]
        if not sel:
            continue
        done = [c["emptying_time_s"] for c in sel if c["emptying_time_s"] is not None]
        nb = sum(c["blocked"] for c in sel)
        capped = [c["record_length_s"] for c in sel if c["record"] == "truncated"]
        ours = (f"{np.mean(done):.2f} s (range {min(done):.2f}–{max(done):.2f}, {len(done)} emptied)"
                if done else "none emptied")
        ours += f"; {nb}/{len(sel)} blocked"
        if capped:
            ours += f"; {len(capped)} still flowing at the cap {max(capped):.1f} s"
        rows.append(row(f"{label}emptying time at c = {c_rel:g} c_max [s]", PAPER[key], _mean(done),
                        headline=f"{prefix}emptying_time_c{c_rel:g}", ours_text=ours,
                        note="mean over the runs that emptied; a run that blocks has no emptying time"))
    return rows


def _alpha_lambda_rows(cases) -> list:
    rows = []
    by_c = _by_c(cases)
    for c_rel in sorted(by_c):
        fits = [c for c in by_c[c_rel] if c["alpha"] is not None and c["lam"] is not None]
        if not fits:
            continue
        al = float(np.mean([c["alpha"] for c in fits]))
        la = float(np.mean([c["lam"] for c in fits]))
        text = f"α = {al:.3f}, λ = {la:.3f} ({len(fits)} fits)"
        label = f"c = {c_rel:g} c_max"
        if c_rel <= 0.0:
            rows.append(row(f"fitted α, λ at {label} (h from the mass through the hopper's area)",
                            PAPER["mass_flow_alpha_lambda"], text, headline="alpha_lambda_c0", ours_text=text,
                            holds=al >= 1.0 - ALPHA_TOLERANCE and la <= LAMBDA_TOLERANCE))
        elif c_rel >= C_MAX:
            rows.append(row(f"fitted α at {label} [1]", PAPER["alpha_blockade"], al,
                            headline=f"alpha_c{c_rel:g}", ours_text=text))
            rows.append(row(f"fitted λ at {label} [1]", PAPER["lambda_blockade"], la,
                            headline=f"lambda_c{c_rel:g}", ours_text=text))
        else:
            rows.append(row(f"fitted α, λ at {label}", PAPER["irregular_alpha_lambda"], text,
                            headline=f"alpha_lambda_c{c_rel:g}", ours_text=text,
                            holds=al < 1.0 and la > LAMBDA_POSITIVE))
    return rows


def _bracket_text(thr) -> str:
    lo, hi = thr
    if lo is not None and hi is not None:
        return f"between {lo:g} and {hi:g} c_max"
    if lo is not None:
        return f"above {lo:g} c_max (no c blocked every run)"
    if hi is not None:
        return f"at or below {hi:g} c_max (no wet c emptied every run)"
    return "not bracketed (no c at which every run emptied, none at which every run blocked)"


def _blockade_rows(cases, prefix="", label="") -> list:
    rows = []
    thr = blockade_threshold(cases)
    if thr is not None:
        lo, hi = thr
        middle = 0.5 * (lo + hi) if lo is not None and hi is not None else None
        rows.append(row(f"{label}blockade threshold c/c_max (every seed emptied below, every seed blocked above)",
                        PAPER["blockade_bracket"], middle, headline=f"{prefix}blockade_threshold",
                        ours_text=_bracket_text(thr),
                        note="ours = the middle of our bracket; the paper's lies between its 0.25 c_max case "
                             "(empties in 31 s) and c_max (blocks)"))
    cm = _by_c(cases).get(C_MAX, [])
    if cm:
        nb = sum(c["blocked"] for c in cm)
        rows.append(row(f"{label}blockade at c = c_max", PAPER["blockade_at_cmax"], f"{nb}/{len(cm)} runs blocked",
                        headline=f"{prefix}blockade_at_cmax", holds=nb == len(cm)))
    return rows


def _reading_headline(entry) -> str:
    speed = "" if entry["gate_speed_m_s"] is None else f"{entry['gate_speed_m_s']:g}"
    return f"reading_T_{entry['bed_datum']}_{entry['gate']}{speed}_{entry['emptying_time_definition']}"


def _fmt(x, f=".3f", none="n/a"):
    return none if x is None else format(x, f)


def _reading_rows(readings) -> list:
    """The dry case under every reading, side by side; first the paper's most likely one."""
    rows = []
    likely = [e for e in readings if e["most_likely"]]
    m = MOST_LIKELY_READING
    likely_label = (f"{reading_label((m['bed_datum'], m['gate'], m['gate_speed_m_s']))}, T = "
                    f"{EMPTYING_TIME_READINGS[m['emptying_time']].split(' (')[0]}")
    quantity = f"dry emptying time at the paper's most likely reading ({likely_label}) [s]"
    if likely and likely[0]["emptying_time_s"] is not None:
        e = likely[0]
        rows.append(row(quantity, PAPER["T_d"], e["emptying_time_s"], headline="dry_emptying_time_most_likely",
                        ours_text=f"{e['emptying_time_s']:.3f} s ± {_fmt(e['emptying_time_sd_s'])} (std over "
                                  f"{e['n_with_time']} runs)", note=f"why this reading: {MOST_LIKELY_WHY}"))
        for h, name in (("free_surface", "free-surface h (camera)"), ("mass", "h ∝ M")):
            al, la = e[f"alpha_{h}"], e[f"lam_{h}"]
            text = (f"α = {_fmt(al)} ± {_fmt(e[f'alpha_{h}_se'])}, λ = {_fmt(la)} ± {_fmt(e[f'lam_{h}_se'])} "
                    f"(± = SE over {e['n_runs']} runs; mean fit SE of α {_fmt(e[f'alpha_{h}_fit_se'])})")
            rows.append(row(f"fitted α, λ of the dry case at the most likely reading, {name}",
                            PAPER["mass_flow_alpha_lambda"], text, ours_text=text,
                            headline=f"alpha_lambda_c0_most_likely_{h}",
                            holds=None if al is None else (al >= 1.0 - ALPHA_TOLERANCE and la <= LAMBDA_TOLERANCE)))
    else:
        rows.append(row(quantity, PAPER["T_d"], None, headline="dry_emptying_time_most_likely",
                        resolved=False, not_resolved_why="the runs of this reading are not in this results folder "
                        "(yade_scripts/tables/pea_silo.reference.table holds them)",
                        note=f"why this reading: {MOST_LIKELY_WHY}"))
    for e in readings:
        T = e["emptying_time_s"]
        text = ("n/a (the run did not record the last grain)" if T is None else
                f"{T:.3f} s (± {_fmt(e['emptying_time_sd_s'])}, {e['n_with_time']} runs); α free surface "
                f"{_fmt(e['alpha_free_surface'])}, α h ∝ M {_fmt(e['alpha_mass'])}")
        rows.append(row(f"dry T, {e['label']}, T = {EMPTYING_TIME_SHORT[e['emptying_time_definition']]} [s]",
                        PAPER["T_d"], T, headline=_reading_headline(e), ours_text=text,
                        note=("the paper's most likely reading; " if e["most_likely"] else "")
                        + e["emptying_time_meaning"]))
    return rows


def beverloo_checks(cases) -> list:
    """:func:`beverloo_hopper_check` for both bed datums of the paper's dry bed (0.21 m,
    Fig. 2a) and for every other dry bed height present, with the dry times measured at
    each (every gate, 99 % and last grain) and the paper's T_d."""
    dry = [c for c in cases if is_dry(c) and "readings_by_time" in c
           and set(dict(c.get("variant") or [])) <= set(READING_FIELDS)]
    paper_bed = PeaSiloParams().bed_height_m
    beds = sorted({(d, paper_bed) for d in BED_DATUMS_ORDER} | {(c["bed_datum"], c["bed_height_m"]) for c in dry},
                  key=lambda k: (k[1] != paper_bed, BED_DATUMS_ORDER.index(k[0]), k[1]))
    out = []
    for datum, bed in beds:
        p = PeaSiloParams(bed_datum=datum, bed_height_m=bed)
        times = {"paper_T_d": PAPER["T_d"].value} if bed == paper_bed else {}
        for c in dry:
            if (c["bed_datum"], c["bed_height_m"]) != (datum, bed):
                continue
            gate = c["gate"] if c["gate"] == "instant" else f"sliding{c['gate_speed_m_s']:g}"
            for tdef in EMPTYING_TIME_READINGS:
                T = c["readings_by_time"][tdef]["emptying_time_s"]
                if T is not None:
                    times.setdefault(f"dem_{gate}_{tdef}", []).append(T)
        times = {k: (float(np.mean(v)) if isinstance(v, list) else v) for k, v in times.items()}
        entry = beverloo_hopper_check(p, times)
        entry["bed_height_m"] = bed
        out.append(entry)
    return out


def _beverloo_rows(checks) -> list:
    rows = []
    for chk in checks:
        lo, hi = chk["hopper_time_range_s"]
        F = chk["hopper_factors"]
        imp = chk["implied"]
        bits = [f"T_flat {chk['flat_slot_time_s']:.3f} s / F = {min(F):.2f}-{max(F):.2f}"]
        for name in ("dem_instant_mass_99", "paper_T_d"):
            if name in imp:
                cf = imp[name]["C_with_hopper_factor"]
                who = "DEM (instant gate, 99 %)" if name.startswith("dem") else "paper"
                bits.append(f"{who} T = {imp[name]['emptying_time_s']:.3f} s implies the flat-slot C = "
                            f"{min(cf):.2f}-{max(cf):.2f} after F")
        where = "outlet plane" if chk["bed_datum"] == "outlet_plane" else "hopper top"
        rows.append(row(f"Beverloo slot (C = {chk['C']:g}, k = {chk['k']:g}) × Rose–Tanaka hopper factor "
                        f"(θ = {chk['hopper_half_angle_deg']:.1f}°, β_d = 45–60°): dry T, "
                        f"{chk['bed_height_m']:g} m bed "
                        f"from the {where} [s]", None, 0.5 * (lo + hi), ours_text=f"{lo:.3f}–{hi:.3f} s",
                        headline=f"beverloo_rose_tanaka_{chk['bed_datum']}_{chk['bed_height_m']:g}",
                        note="; ".join(bits) + " (a C near 1 after F = consistent with Beverloo with a hopper)"))
    return rows


def wall_load_table(cases) -> list:
    """The summary's ``wall_load_before_open``: per case, the bottom's −F_z/(M g) before
    the outlet opened (hopper walls + lid; < 1 = part of the bed hangs on the other walls),
    the front/back walls' share and every wall together (≈ 1: the walls carry the bed)."""
    return [dict(state_id=c["state_id"], c_over_cmax=c["c_over_cmax"], seed=c["seed"], silo_depth_m=c["silo_depth_m"],
                 front_back_bridges=c["front_back_bridges"], bed_datum=c["bed_datum"],
                 bottom_load_fraction=c["bottom_load_fraction"], front_back_load_fraction=c["front_back_load_fraction"],
                 walls_total_load_fraction=c["walls_total_load_fraction"])
            for c in cases if c.get("bottom_load_fraction") is not None]


def _wall_load_rows(cases) -> list:
    groups = {}
    for c in cases:
        if c.get("bottom_load_fraction") is None:
            continue
        if not set(dict(c.get("variant") or [])) <= set(WET_BOX_FIELDS):
            continue
        groups.setdefault((c["c_over_cmax"], c["silo_depth_m"], bool(c["front_back_bridges"])), []).append(c)
    rows = []
    for (cr, depth, fb), sel in sorted(groups.items()):
        v = [c["bottom_load_fraction"] for c in sel]
        tot = [c["walls_total_load_fraction"] for c in sel if c["walls_total_load_fraction"] is not None]
        box = f"{1e3 * depth:.0f} mm deep" + ("" if fb or cr <= 0 else ", dry front/back walls")
        rows.append(row(f"bottom load before opening −F_z/(M g) (hopper walls + lid), c = {cr:g} c_max, {box} [1]",
                        None, float(np.mean(v)),
                        headline=f"wall_load_c{cr:g}_d{1e3 * depth:.0f}" + ("" if fb else "_nofb"),
                        ours_text=f"{np.mean(v):.3f} (range {min(v):.3f}–{max(v):.3f}, {len(v)} runs)",
                        note=f"< 1: the rest hangs on the front/back and side walls; all walls together "
                             f"{np.mean(tot):.3f} (≈ 1: the accounting closes)" if tot else ""))
    return rows


def _wet_box_rows(table, base_bracket) -> list:
    rows = []
    variants = sorted({(e["silo_depth_m"], e["front_back_bridges"]) for e in table})
    default = PeaSiloParams()
    for depth, fb in variants:
        if (depth, fb) == (default.silo_depth_m, True):
            continue
        sel = [e for e in table if (e["silo_depth_m"], e["front_back_bridges"]) == (depth, fb)]
        box = f"{1e3 * depth:.0f} mm deep" + ("" if fb else ", dry front/back walls")
        for e in sel:
            key = dict(PAPER_WET_CASES).get(e["c_over_cmax"])
            text = (f"{e['n_blocked']}/{e['n_runs']} blocked, {e['n_emptied']} emptied"
                    + (f" (mean T {e['emptying_time_s']:.2f} s)" if e["emptying_time_s"] is not None else "")
                    + (f", {e['n_truncated']} still flowing at {e['record_length_max_s']:.0f} s"
                       if e["n_truncated"] else "")
                    + (f"; bottom load {e['bottom_load_fraction']:.3f}"
                       if e["bottom_load_fraction"] is not None else ""))
            headline = f"wet_box_T_c{e['c_over_cmax']:g}_d{1e3 * depth:.0f}" + ("" if fb else "_nofb")
            if key is not None:
                rows.append(row(f"thin-box check: emptying time at c = {e['c_over_cmax']:g} c_max, {box} [s]",
                                PAPER[key], e["emptying_time_s"], ours_text=text, headline=headline,
                                note=f"blocked = no grain out for {e['blocked_window_s']:g} s"))
            else:
                rows.append(row(f"thin-box check: outcome at c = {e['c_over_cmax']:g} c_max, {box}", None, text,
                                ours_text=text, headline=headline))
        vb = blockade_threshold([dict(c_over_cmax=e["c_over_cmax"], emptying_time_s=e["emptying_time_s"]
                                      if e["n_emptied"] == e["n_runs"] else None,
                                      blocked=e["n_blocked"] == e["n_runs"]) for e in sel])
        moved = threshold_moved(base_bracket, vb)
        rows.append(row(f"thin-box check: does the {box} box move the blockade threshold 2x or more?", None,
                        {True: "yes", False: "no", None: "not decided"}[moved],
                        ours_text=f"{ {True: 'yes', False: 'no', None: 'not decided'}[moved]}: bracket "
                                  f"{_bracket_text(vb) if vb else 'n/a'} against "
                                  f"{_bracket_text(base_bracket) if base_bracket else 'n/a'} (16 mm, bridges on)",
                        headline=f"wet_box_threshold_moves_d{1e3 * depth:.0f}" + ("" if fb else "_nofb")))
    return rows


def _early_warning_rows(ew) -> list:
    if ew is None:
        return []
    if ew.get("status") != "tested":
        return [row("early warning: a fixed rule on the early outflow predicts the blockade (held-out runs)",
                    PAPER["early_warning"], ew.get("status", "not tested"), ours_text=ew.get("status", "not tested"),
                    headline="early_warning", resolved=False,
                    not_resolved_why="not enough wet records across the transition band in this results folder "
                                     "(the early_warning study table holds them)")]
    text = (f"rule {ew['rule']['score']} of the {ew['rule']['height'].replace('_', ' ')} fit on the first "
            f"{ew['rule']['window_fraction']:g} × dry T, threshold {ew['rule']['threshold']:.3g}: hit rate "
            f"{_fmt(ew['hit_rate'], '.2f')} (95 % {_ci(ew['ci95'])}), false alarms "
            f"{_fmt(ew['false_alarm_rate'], '.2f')}, accuracy {_fmt(ew['accuracy'], '.2f')} on {ew['n_test']} held-out "
            f"runs; baselines 'never blocks' {ew['baseline_accuracy']['always_no_blockade']:.2f}, flow-rate drop "
            f"{ew['baseline_accuracy']['flow_rate_drop']:.2f}; {ew['verdict']}")
    return [row("early warning: a fixed rule on the early outflow predicts the blockade (held-out runs)",
                PAPER["early_warning"], text, ours_text=text, headline="early_warning", holds=ew["skill"],
                note=f"trained on seeds {ew['train_seeds']} ({ew['n_train']} runs), scored once on seeds "
                     f"{ew['test_seeds']}")]


def _ci(ci):
    return "n/a" if ci is None else f"{ci[0]:.2f}–{ci[1]:.2f}"


#: the c/c_max band of the early-warning test: around the blockade threshold of the
#: Rumpf bridges in the 16 mm box (every seed emptied at 0.06, every seed blocked from 0.1)
EARLY_WARNING_BAND = (0.05, 0.1)


def early_warning_summary(cases, band=EARLY_WARNING_BAND) -> dict:
    """The summary's ``early_warning``: :func:`early_warning_test` on the standard wet
    cases inside ``band`` (c/c_max), windows on the mean dry T_d of the standard dry
    cases; ``status`` says why it was not tested (too few records for the split, no dry
    run); ``per_run`` keeps the earlier per-run refits (fractions of the record)."""
    std = [c for c in cases if not c.get("variant")]
    per_run = [dict(c_over_cmax=c["c_over_cmax"], seed=c["seed"], blocked=c["blocked"],
                    full_record_regime=c["regime"], partial=c["early_warning"]) for c in std if not is_dry(c)]
    dry = [c for c in std if is_dry(c) and c["emptying_time_s"] is not None and c["flow_rate_kg_per_s"]]
    out = dict(band_c_over_cmax=list(band), per_run=per_run, status="tested")
    wet = [c for c in std if not is_dry(c) and band[0] <= c["c_over_cmax"] <= band[1]
           and c.get("early_record") is not None and c["outcome"] != "truncated"]
    seeds = sorted({c["seed"] for c in wet})
    low = set(seeds[:len(seeds) // 2])
    n_tr, n_te = sum(c["seed"] in low for c in wet), sum(c["seed"] not in low for c in wet)
    if min(n_tr, n_te) < MIN_SPLIT_RECORDS:
        out["status"] = (f"not tested: {len(wet)} wet records in the band {band[0]:g}–{band[1]:g} c_max "
                         f"({n_tr} / {n_te} by seed), at least {MIN_SPLIT_RECORDS} needed on either side")
        return out
    if not dry:
        out["status"] = "not tested: no dry run to set the windows (fractions of the dry emptying time)"
        return out
    T_dry = float(np.mean([c["emptying_time_s"] for c in dry]))
    rate = float(np.mean([c["flow_rate_kg_per_s"] for c in dry]))
    records, left = early_warning_records(wet, T_dry, rate)
    out.update(early_warning_test(records))
    out.update(dry_time_s=T_dry, dry_flow_rate_kg_per_s=rate, n_left_out=left,
               c_values=sorted({c["c_over_cmax"] for c in wet}))
    return out


#: headlines the quick level cannot resolve: its 0.5 s blocked window and 6 s cap are
#: shorter than the paper's 25-31 s wet emptying (a pause is not a blockade)
_QUICK_WHY = ("the quick level calls a run blocked after 0.5 s without a grain and caps it at 6 s, far shorter than "
              "the paper's 25-31 s wet emptying times; the reference level waits 2 s and runs up to 40 s")
UNRESOLVED_PREFIXES = {"quick": ("emptying_time_c", "blockade_", "alpha_c", "lambda_c", "wet_box_",
                                 "calibrated_", "early_warning")}


def resolve_at_level(rows, cases) -> list:
    """Mark the rows the cases' level cannot resolve (:data:`UNRESOLVED_PREFIXES`), and
    the wet α, λ rows at that level (they fit records the window and cap cut)."""
    levels = {c.get("level") for c in cases}
    if len(levels) != 1:
        return rows
    prefixes = UNRESOLVED_PREFIXES.get(levels.pop())
    if not prefixes:
        return rows
    out = []
    for r in rows:
        h = r.get("headline", "")
        wet_fit = h.startswith("alpha_lambda_c") and not (h == "alpha_lambda_c0" or h.startswith("alpha_lambda_c0_"))
        if (h.startswith(prefixes) or wet_fit) and r["verdict"] not in ("no paper value", "not resolved at this level"):
            r = dict(r, verdict_if_resolved=r["verdict"], verdict="not resolved at this level",
                     not_resolved_why=_QUICK_WHY)
        out.append(r)
    return out


def _variant_cases(cases, fields):
    return [c for c in cases if c.get("variant") and set(dict(c["variant"])) <= set(fields)]


def calibrated_cases(cases) -> list:
    """Wet cases run with a given bridge surface tension (the bulk-cohesion calibration)."""
    return [c for c in _variant_cases(cases, CALIBRATION_FIELDS) if not is_dry(c)]


def report_rows(cases, *, readings=None, checks=None, early=None) -> list:
    """Paper-versus-ours rows of the summary (:func:`analysis.paper.row`): the level's
    own runs first (the rows earlier versions had), then the readings of the dry case,
    the Beverloo–Rose–Tanaka check, the wall loads, the thin-box check, the calibrated
    bridges and the early-warning test."""
    std = [c for c in cases if not c.get("variant")]
    rows = _dry_rows(std) + _wet_time_rows(std) + _alpha_lambda_rows(std) + _blockade_rows(std)
    if readings is None:
        readings = dry_readings(cases)
    if readings:
        rows += _reading_rows(readings)
    if checks is not None:
        rows += _beverloo_rows(checks)
    rows += _wall_load_rows(cases)
    if [c for c in _variant_cases(cases, WET_BOX_FIELDS) if not is_dry(c)]:
        rows += _wet_box_rows(wet_box_table(cases), blockade_threshold(std) if std else None)
    cal = calibrated_cases(cases)
    if cal:
        rows += _wet_time_rows(cal, "calibrated_", "calibrated bridges: ")
        rows += _blockade_rows(cal, "calibrated_", "calibrated bridges: ")
    rows += _early_warning_rows(early)
    return resolve_at_level(rows, cases)


def summarize(cases) -> Summary:
    """The numbers of summary.json (per-case table, dry T_d, the readings, the
    Beverloo–Rose–Tanaka check, wall loads, the thin-box check, the early-warning test)
    and the report rows, from the cases of :func:`analyze_run`."""
    cases = sorted(cases, key=lambda c: (c["c_over_cmax"], c["seed"]))
    std = [c for c in cases if not c.get("variant")]
    dry = [c["emptying_time_s"] for c in std if is_dry(c) and c["emptying_time_s"] is not None]
    readings = dry_readings(cases)
    checks = beverloo_checks(cases)
    early = early_warning_summary(cases)
    numbers = dict(
        dry_emptying_time_s=float(np.mean(dry)) if dry else None,
        dry_emptying_time_definition="time from opening until 99 % of the bed mass has left",
        dry_emptying_time_reading="the level's own runs: bed from the outlet plane, lid removed at once (every "
                                  "reading side by side: readings)",
        cases=[{k: c.get(k) for k in CASE_KEYS} for c in cases],
        early_warning=early,
        early_warning_per_run=early["per_run"],
        early_warning_table=hits_and_misses(std),
        readings=readings,
        most_likely_reading=dict(MOST_LIKELY_READING, why=MOST_LIKELY_WHY),
        beverloo_hopper_check=checks,
        wall_load_before_open=wall_load_table(cases),
        wet_box=wet_box_table(cases),
        calibrated_sweep=[{k: c.get(k) for k in CASE_KEYS} for c in calibrated_cases(cases)],
        host_cores=os.cpu_count(),
    )
    return Summary(numbers=numbers, report=report_rows(cases, readings=readings, checks=checks, early=early))


# --------------------------------------------------------------------------------------
# studies (their own tables; summaries kept in docs/studies/pea_silo_<study>.json)
# --------------------------------------------------------------------------------------
def _run_rows(cases) -> list:
    keys = ("state_id", "c_over_cmax", "seed", "silo_depth_m", "front_back_bridges", "outcome", "emptying_time_s",
            "discharged_fraction", "record_length_s", "bottom_load_fraction", "blocked_window_s", "cpu_time_s",
            "variant")
    return [{k: c.get(k) for k in keys} for c in sorted(cases, key=lambda c: (c["c_over_cmax"], c["seed"]))]


def _entries_bracket(entries):
    """:func:`blockade_threshold` of the entries of :func:`wet_box_table` (one setting)."""
    return blockade_threshold([dict(c_over_cmax=e["c_over_cmax"],
                                    emptying_time_s=e["emptying_time_s"] if e["n_emptied"] == e["n_runs"] else None,
                                    blocked=e["n_blocked"] == e["n_runs"]) for e in entries])


def build_wet_box(runs) -> dict:
    """The thin-box study from its runs: the table of :func:`wet_box_table`, the wall
    loads, and for each box other than the 16 mm one with bridges whether the blockade
    threshold moved 2x or more (:func:`threshold_moved`)."""
    cases = [dict(analyze_run(r), level=r.settings.get("level")) for r in runs]
    table = wet_box_table(cases)
    default = PeaSiloParams()
    base = [e for e in table if (e["silo_depth_m"], e["front_back_bridges"]) == (default.silo_depth_m, True)]
    base_bracket = _entries_bracket(base) if base else None
    moves = {}
    for depth, fb in sorted({(e["silo_depth_m"], e["front_back_bridges"]) for e in table}):
        if (depth, fb) == (default.silo_depth_m, True):
            continue
        vb = _entries_bracket([e for e in table if (e["silo_depth_m"], e["front_back_bridges"]) == (depth, fb)])
        moves[f"depth_{depth:g}_front_back_bridges_{fb}"] = dict(
            bracket=list(vb) if vb else None, base_bracket=list(base_bracket) if base_bracket else None,
            moved_2x=threshold_moved(base_bracket, vb))
    return dict(table=table, base_bracket=list(base_bracket) if base_bracket else None, threshold_moves=moves,
                wall_load_before_open=wall_load_table(cases), runs=_run_rows(cases))


def wet_box_study_rows(study) -> list:
    base = study.get("base_bracket")
    rows = _wet_box_rows(study["table"], tuple(base) if base else None)
    src = study.get("source", "")
    return [dict(r, headline="study_" + r["headline"], note=(r.get("note", "") + f"; {src}").strip("; "))
            for r in rows]


def build_early_warning(runs) -> dict:
    """The early-warning study from its runs: :func:`early_warning_test` on every wet
    run of its table (its band is the range of its c/c_max), windows on its dry runs."""
    cases = [dict(analyze_run(r), level=r.settings.get("level")) for r in runs]
    wet = [c for c in cases if not is_dry(c)]
    if not wet:
        raise ValueError("early_warning: the study's runs hold no wet run")
    band = (min(c["c_over_cmax"] for c in wet), max(c["c_over_cmax"] for c in wet))
    settings = {json.dumps(c["variant"]) for c in wet}
    if len(settings) != 1:
        raise ValueError(f"early_warning: the wet runs of the study have {len(settings)} settings "
                         f"({sorted(settings)}); the test needs one")
    own = json.loads(settings.pop())
    dry = [dict(c, variant=[]) for c in cases if is_dry(c) and not c["variant"]]
    ew = early_warning_summary([dict(c, variant=[]) for c in wet] + dry, band=band)
    ew["setting"] = own
    return dict(early_warning=ew, runs=_run_rows(cases))


def early_warning_study_rows(study) -> list:
    rows = _early_warning_rows(study["early_warning"])
    src = study.get("source", "")
    return [dict(r, headline="study_" + r["headline"], note=(r.get("note", "") + f"; {src}").strip("; "))
            for r in rows]


STUDIES = {
    "wet_box": Study(
        title="pea_silo thin-box check (issue 17): 16 mm vs 30 mm box, dry front/back walls, at 0.1 and 0.25 c_max",
        required_keys=("table", "threshold_moves", "wall_load_before_open"),
        report_rows=wet_box_study_rows,
        build=build_wet_box),
    "early_warning": Study(
        title="pea_silo early-warning test (seed 000, Sec. 5): a rule fixed on seeds 1-3, scored on seeds 4-6",
        required_keys=("early_warning",),
        report_rows=early_warning_study_rows,
        build=build_early_warning),
}


def build_calibrated_sweep(runs) -> dict:
    """The capillary sweep at the calibrated bridges (table written from the
    pea_cohesion_test calibration): per c/c_max the outcomes and emptying times, the
    blockade bracket, beside the Rumpf reading (the reference level's sweep)."""
    cases = [dict(analyze_run(r), level=r.settings.get("level")) for r in runs]
    cal = calibrated_cases(cases)
    if not cal:
        raise ValueError("calibrated_sweep: the study's runs hold no wet run with a given surface tension")
    by_c = _by_c(cal)
    table = [dict(c_over_cmax=cr, surface_tension_N_per_m=sel[0]["bridge_surface_tension_N_per_m"], n_runs=len(sel),
                  n_blocked=sum(c["outcome"] == "blocked" for c in sel),
                  n_emptied=sum(c["emptying_time_s"] is not None for c in sel),
                  n_truncated=sum(c["outcome"] == "truncated" for c in sel),
                  emptying_time_s=_mean([c["emptying_time_s"] for c in sel]))
             for cr, sel in sorted(by_c.items())]
    thr = blockade_threshold(cal)
    return dict(table=table, blockade_bracket=list(thr) if thr else None, runs=_run_rows(cal),
                cases=[{k: c.get(k) for k in CASE_KEYS} for c in cal])


def calibrated_sweep_rows(study) -> list:
    cases = study["cases"]
    rows = _wet_time_rows(cases, "study_calibrated_", "calibrated bridges: ") + \
        _blockade_rows(cases, "study_calibrated_", "calibrated bridges: ")
    src = study.get("source", "")
    return [dict(r, note=(r.get("note", "") + f"; {src}").strip("; ")) for r in rows]


STUDIES["calibrated_sweep"] = Study(
    title="pea_silo capillary sweep at the bridges calibrated against the DEM's bulk cohesion (pea_cohesion_test)",
    required_keys=("table", "blockade_bracket", "cases"),
    report_rows=calibrated_sweep_rows,
    build=build_calibrated_sweep)
