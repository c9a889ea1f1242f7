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
from analysis.scenario import Headline, Summary
from silolib.params.pea_silo import PeaSiloParams

SCENARIO = "pea_silo"
EMPTY_FRACTION = 0.99          # T_d: this fraction of the bed mass has left
H_EMPTY_FRACTION = 0.01        # T_h: h(t) first below this fraction of h_bed
N_FIT_SAMPLES = 200            # samples of h(t) used in a fit
EARLY_FRACTIONS = (0.2, 0.3, 0.5)
HOLDUP_MAX_FRACTION = 0.05     # a stopped flow with at most this mass fraction left is "emptied with hold-up"
LAMBDA_POSITIVE = 0.1          # a fitted λ counts as "> 0" above this (dry fits sit at the bound 0)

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
             "beverloo_C", "alpha_mass_height", "lam_mass_height", "flow_rate_kg_per_s", "outcome")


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
# one run
# --------------------------------------------------------------------------------------
def run_params(run) -> PeaSiloParams:
    """The parameter set of a run record."""
    return PeaSiloParams.from_table_row(dict(run.params))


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
    h = bed_height(m, bed_mass, p.bed_height_m, p.bed_cross_section_m2)
    return dict(params=p, bed_mass=bed_mass, exit_t=exit_t, exit_m=exit_m, t_open=t_open, te=te, me=me,
                T_d=T_d, kind=kind, t_end=t_end, t_record_end=t_rec_end, t=t, m=m, h=h)


def _nan_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


def analyze_run(run) -> dict:
    """The numbers of one run record: one flat, JSON-safe dict (the keys of
    :data:`CASE_KEYS`, the headlines, the fit and the early-warning refits)."""
    r = height_record(run)
    p, a, bed_mass, te, me, kind = r["params"], run.attrs, r["bed_mass"], r["te"], r["me"], r["kind"]
    T_d, t, m, h, t_end = r["T_d"], r["t"], r["m"], r["h"], r["t_end"]
    t_full, m_full = discharge_curve(r["exit_t"], r["exit_m"], r["t_open"], r["t_record_end"],
                                     n=4 * N_FIT_SAMPLES)
    T_h = height_emptying_time(t_full, bed_height(m_full, bed_mass, p.bed_height_m, p.bed_cross_section_m2),
                               p.bed_height_m)
    # second definition (sensitivity of the fit to the hopper): mass-proportional height
    h_mass = p.bed_height_m * (1.0 - m / bed_mass)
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
    out = dict(state_id=run.state_id, c_over_cmax=p.cohesion_over_cmax, seed=p.seed,
               silo_depth_m=p.silo_depth_m, friction_wall=p.friction_wall,
               friction_grain=p.friction_grain, young_modulus_Pa=p.young_modulus_Pa,
               timestep_fraction=p.timestep_fraction, bed_height_m=p.bed_height_m,
               n_grains=int(a["n_grains_bed"]), bed_mass_kg=bed_mass, record=kind,
               blocked=blocked, outcome=result,
               emptying_time_s=T_d if result in ("emptied", "emptied_holdup") else None,
               height_emptying_time_s=T_h if math.isfinite(T_h) else None,
               record_length_s=t_end, discharged_fraction=float(me[-1] / bed_mass),
               flow_rate_kg_per_s=rate if math.isfinite(rate) else None,
               alpha=None, lam=None, alpha_se=None, lam_se=None, fit_T_s=None, fit_rms_m=None,
               fit_h_bed_m=None, fit_h_plateau_m=None,
               regime=regime, n_arch_grains=int(len(arch.data)) if arch is not None else None,
               arch_ids=[int(i) for i in arch.data] if blocked and arch is not None else [],
               cpu_time_s=float(a["cpu_time_s"]), particle_steps=int(a["particle_steps"]),
               particle_steps_per_s=float(a["particle_steps_per_s"]), level=run.settings.get("level"),
               blocked_window_s=a.get("blocked_window_s"))
    if fit is not None:
        out.update(alpha=_nan_none(fit.alpha), lam=_nan_none(fit.lam), alpha_se=_nan_none(fit.alpha_se),
                   lam_se=_nan_none(fit.lam_se), fit_T_s=_nan_none(fit.T), fit_rms_m=_nan_none(fit.residual_rms),
                   fit_h_bed_m=_nan_none(fit.h_bed), fit_h_plateau_m=_nan_none(fit.h_plateau))
    out.update(beverloo_C=beverloo_C,
               alpha_mass_height=_nan_none(fit_mass.alpha) if fit_mass else None,
               lam_mass_height=_nan_none(fit_mass.lam) if fit_mass else None)
    out["early_warning"] = early_warning(t, h, t_end) if p.cohesion_over_cmax > 0 else []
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


def _wet_time_rows(cases) -> list:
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
        rows.append(row(f"emptying time at c = {c_rel:g} c_max [s]", PAPER[key], _mean(done),
                        headline=f"emptying_time_c{c_rel:g}", ours_text=ours,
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
            rows.append(row(f"fitted α, λ at {label}", PAPER["mass_flow_alpha_lambda"], text,
                            headline="alpha_lambda_c0", ours_text=text,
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


def _blockade_rows(cases) -> list:
    rows = []
    thr = blockade_threshold(cases)
    if thr is not None:
        lo, hi = thr
        if lo is not None and hi is not None:
            ours = f"between {lo:g} and {hi:g} c_max"
        elif lo is not None:
            ours = f"above {lo:g} c_max (no c blocked every run)"
        elif hi is not None:
            ours = f"at or below {hi:g} c_max (no wet c emptied every run)"
        else:
            ours = "not bracketed (no c at which every run emptied, none at which every run blocked)"
        middle = 0.5 * (lo + hi) if lo is not None and hi is not None else None
        rows.append(row("blockade threshold c/c_max (every seed emptied below, every seed blocked above)",
                        PAPER["blockade_bracket"], middle, headline="blockade_threshold", ours_text=ours,
                        note="ours = the middle of our bracket; the paper's lies between its 0.25 c_max case "
                             "(empties in 31 s) and c_max (blocks)"))
    cm = _by_c(cases).get(C_MAX, [])
    if cm:
        nb = sum(c["blocked"] for c in cm)
        rows.append(row("blockade at c = c_max", PAPER["blockade_at_cmax"], f"{nb}/{len(cm)} runs blocked",
                        headline="blockade_at_cmax", holds=nb == len(cm)))
    return rows


def report_rows(cases) -> list:
    """Paper-versus-ours rows of the summary (:func:`analysis.paper.row`)."""
    return _dry_rows(cases) + _wet_time_rows(cases) + _alpha_lambda_rows(cases) + _blockade_rows(cases)


def summarize(cases) -> Summary:
    """The numbers of summary.json (per-case table, dry T_d, early warning) and the
    report rows, from the cases of :func:`analyze_run`."""
    cases = sorted(cases, key=lambda c: (c["c_over_cmax"], c["seed"]))
    dry = [c["emptying_time_s"] for c in cases if is_dry(c) and c["emptying_time_s"] is not None]
    numbers = dict(
        dry_emptying_time_s=float(np.mean(dry)) if dry else None,
        dry_emptying_time_definition="time from opening until 99 % of the bed mass has left",
        cases=[{k: c[k] for k in CASE_KEYS} for c in cases],
        early_warning=[dict(c_over_cmax=c["c_over_cmax"], seed=c["seed"], blocked=c["blocked"],
                            full_record_regime=c["regime"], partial=c["early_warning"])
                       for c in cases if not is_dry(c)],
        early_warning_table=hits_and_misses(cases),
        host_cores=os.cpu_count(),
    )
    return Summary(numbers=numbers, report=report_rows(cases))
