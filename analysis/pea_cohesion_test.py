"""pea_cohesion_test analysis: the bulk cohesion of the DEM pea material as a function of
the liquid bridges' surface tension, and the surface tension that gives the silo's
c/c_max × 10.6 kPa (issue 17, beyond seed 000).

Per run (:func:`analyze_run`): the shear stress τ = σ_xz and the normal stress
σ_n = −σ_zz of a periodic cell in simple shear at constant normal stress, averaged over
the steady window of the shear (strain from ``steady_from_strain`` to the end; standard
error by block averages) and at the peak (largest running mean over a strain of
``PEAK_WINDOW_STRAIN``).  Over the runs of one surface tension (several normal
stresses, seeds pooled) the Mohr–Coulomb line τ = c + μ σ_n
(:func:`mohr_coulomb_fit`) gives the bulk cohesion c [Pa] and the friction
coefficient μ; c(γ) over the surface tensions is the calibration curve, and
:func:`calibrate_surface_tension` inverts it for the silo's sweep points.  The paper's
c_max (10.6 kPa, seed 000 Sec. 2) is what Rumpf's relation was meant to give at its
γ: :data:`PAPER` compares.  Pure code: the results folder is read by
:mod:`analysis.pipeline`, figures by :mod:`analysis.figures.pea_cohesion_test`.
"""
from __future__ import annotations

import math
import os

import numpy as np

from analysis.paper import PaperValue, row
from analysis.scenario import Headline, Summary
from silolib import materials
from silolib.params.pea_cohesion_test import PeaCohesionTestParams
from silolib.params.pea_silo import SOLID_FRACTION_ESTIMATE, PeaSiloParams

SCENARIO = "pea_cohesion_test"
PEAK_WINDOW_STRAIN = 0.02       # running mean of τ over this much strain for the peak
N_BLOCKS = 5                    # blocks of the steady window for the standard error of a mean
#: the silo's sweep points (pea_silo tables): c/c_max at which the calibrated γ is wanted
SILO_SWEEP_C_OVER_CMAX = (0.06, 0.075, 0.1, 0.25, 1.0)
ZERO_COHESION_SE = 2.0          # the dry c counts as 0 within this many standard errors

_PEA = PeaSiloParams()
C_MAX_REASON = ("the paper gives no uncertainty for c_max; ±25 %, the policy's widest plain band: a bridge mapping "
                "whose DEM cohesion lies within it would need no calibration")
PAPER = {
    "c_max": PaperValue(_PEA.cohesion_max_Pa, "Pa", "seed 000, Sec. 2 (wet pea with capillary cohesion "
                        "c_max = 10,6 kPa, Fig. 2b)", tolerance_rel=0.25, reason=C_MAX_REASON),
}

HEADLINES = (
    Headline("steady_shear_stress_Pa", "steady shear stress τ", "Pa"),
    Headline("steady_normal_stress_Pa", "normal stress during the steady shear", "Pa", in_max=False,
             why_not_in_max="held by the servo at the row's target: its error is the servo's, not the physics'"),
    Headline("steady_friction_coefficient", "τ / σ_n in the steady shear", "1"),
)

#: the protocol the calibration adopts when it has a curve (docs/pea_silo.md, "Bulk cohesion"): the cell
#: compacted wet cannot reach the silo's stresses with bridges of γ ≥ 15.9 N/m (the servo fails), so only
#: the dry-compacted protocol spans the targets; the other is shown beside it where both were run
ADOPTED_PROTOCOL = "at_shear_start"
PROTOCOL_NAMES = {"at_shear_start": "compacted dry, bridges switched on at the shear start",
                  "before_compaction": "compacted with the bridges on"}

CASE_KEYS = ("state_id", "level", "seed", "surface_tension_N_per_m", "bridges_formed", "normal_stress_target_Pa",
             "n_grains",
             "inertial_number", "steady_shear_stress_Pa", "steady_shear_stress_se_Pa", "steady_normal_stress_Pa",
             "steady_normal_stress_se_Pa", "steady_friction_coefficient", "peak_shear_stress_Pa",
             "peak_normal_stress_Pa", "solid_fraction_compacted", "steady_solid_fraction", "stale_shear_bias_Pa",
             "mean_liquid_bridges", "cpu_time_s", "particle_steps_per_s")


# --------------------------------------------------------------------------------------
# pure functions
# --------------------------------------------------------------------------------------
def block_mean_se(values, n_blocks=N_BLOCKS):
    """(mean, standard error) of a correlated series by block averages: the SE of the
    mean of ``n_blocks`` contiguous blocks (std of the block means / √n_blocks)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size < n_blocks:
        raise ValueError(f"values: {v.size} finite samples for {n_blocks} blocks")
    blocks = np.array([b.mean() for b in np.array_split(v, n_blocks)])
    return float(v.mean()), float(blocks.std(ddof=1) / math.sqrt(n_blocks))


def running_peak(strain, tau, window):
    """(index, value) of the largest mean of ``tau`` over a strain window of width
    ``window`` (the mean of the samples in [γ_i, γ_i + window]); the peak strength."""
    g = np.asarray(strain, float)
    t = np.asarray(tau, float)
    if g.shape != t.shape or g.size == 0:
        raise ValueError("tau: needs one value per strain sample")
    best = (0, -math.inf)
    for i in range(g.size):
        sel = (g >= g[i]) & (g <= g[i] + window)
        if g[i] + window > g[-1] + 1e-12:
            break
        m = float(t[sel].mean())
        if m > best[1]:
            best = (i, m)
    if not math.isfinite(best[1]):
        best = (int(np.argmax(t)), float(np.max(t)))
    return best


def mohr_coulomb_fit(normal_stress_Pa, shear_stress_Pa, shear_stress_se_Pa=None):
    """Mohr–Coulomb line τ = c + μ σ_n through (σ_n, τ) points [Pa].

    Parameters
    ----------
    normal_stress_Pa, shear_stress_Pa : arrays [Pa]   one point per test.
    shear_stress_se_Pa : array [Pa], optional         standard error of each τ.

    Returns
    -------
    dict: c [Pa], mu [1], friction_angle_deg, c_se [Pa] and mu_se [1] (the larger of
    the scatter about the line and of the points' own errors propagated), the two
    parts (``c_se_scatter``, ``c_se_points``), n, n_normal_stresses, and the line's
    apex on the tension side, ``tensile_strength`` = c/μ [Pa] (None for μ ≤ 0) with its
    SE (c and μ taken as independent): the Mohr–Coulomb reading of the tensile strength
    Rumpf's relation gives.

    Notes
    -----
    Ordinary least squares; the scatter error is s² (AᵀA)⁻¹ with s² = Σr²/(n − 2)
    (none for n = 2), the points' error (AᵀA)⁻¹ Aᵀ diag(se²) A (AᵀA)⁻¹.  ValueError
    naming ``normal_stress_Pa`` with fewer than 3 distinct normal stresses (a line
    through two says nothing of its own error) or a non-positive one.
    """
    s = np.asarray(normal_stress_Pa, float).ravel()
    t = np.asarray(shear_stress_Pa, float).ravel()
    if s.shape != t.shape:
        raise ValueError(f"shear_stress_Pa: {t.size} values for {s.size} normal stresses")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(t))):
        raise ValueError("normal_stress_Pa: the points must be finite")
    if np.any(s <= 0):
        raise ValueError("normal_stress_Pa: a Mohr-Coulomb fit needs normal stresses > 0 Pa (a test without normal "
                         "stress has no point on the line)")
    n_levels = np.unique(np.round(s / s.max(), 2)).size
    if n_levels < 3:
        raise ValueError(f"normal_stress_Pa: {n_levels} distinct normal stress(es); the Mohr-Coulomb intercept "
                         "needs at least 3")
    A = np.c_[np.ones_like(s), s]
    AtA_inv = np.linalg.inv(A.T @ A)
    coef = AtA_inv @ A.T @ t
    r = t - A @ coef
    dof = s.size - 2
    cov_scatter = (float(r @ r) / dof) * AtA_inv if dof > 0 else np.full((2, 2), np.nan)
    if shear_stress_se_Pa is not None:
        se = np.asarray(shear_stress_se_Pa, float).ravel()
        if se.shape != s.shape or np.any(~np.isfinite(se)) or np.any(se < 0):
            raise ValueError("shear_stress_se_Pa: one finite error >= 0 per point")
        cov_points = AtA_inv @ A.T @ np.diag(se ** 2) @ A @ AtA_inv
    else:
        cov_points = np.zeros((2, 2))
    sc = np.sqrt(np.abs(np.diag(cov_scatter)))
    sp = np.sqrt(np.abs(np.diag(cov_points)))
    c_se = float(np.nanmax([sc[0], sp[0]]))
    mu_se = float(np.nanmax([sc[1], sp[1]]))
    apex = float(coef[0] / coef[1]) if coef[1] > 0 else None
    return dict(c=float(coef[0]), mu=float(coef[1]), friction_angle_deg=float(math.degrees(math.atan(coef[1]))),
                c_se=c_se, mu_se=mu_se, tensile_strength=apex,
                tensile_strength_se=(float(math.hypot(c_se / coef[1], coef[0] * mu_se / coef[1] ** 2))
                                     if apex is not None else None),
                c_se_scatter=float(sc[0]) if dof > 0 else None, c_se_points=float(sp[0]),
                n=int(s.size), n_normal_stresses=int(n_levels))


def calibrate_surface_tension(gammas, cohesions, cohesion_se, target_Pa):
    """Surface tension [N/m] at which the measured curve c(γ) reaches ``target_Pa``:
    linear interpolation between the two measured γ that bracket it (the curve sorted
    by γ must increase there), with the standard error of c carried through the local
    slope, σ_γ = σ_c / (dc/dγ).  Returns (γ, σ_γ) or (None, None) when the target lies
    outside the measured range."""
    g = np.asarray(gammas, float)
    c = np.asarray(cohesions, float)
    e = np.asarray(cohesion_se, float)
    if not (g.shape == c.shape == e.shape) or g.size < 2:
        raise ValueError("gammas: need at least two (γ, c, se) points of equal length")
    order = np.argsort(g)
    g, c, e = g[order], c[order], e[order]
    for k in range(g.size - 1):
        lo, hi = c[k], c[k + 1]
        if lo <= target_Pa <= hi and hi > lo:
            w = (target_Pa - lo) / (hi - lo)
            gamma = float(g[k] + w * (g[k + 1] - g[k]))
            slope = (hi - lo) / (g[k + 1] - g[k])
            c_err = float(math.hypot((1 - w) * e[k], w * e[k + 1]))
            return gamma, float(c_err / slope)
    return None, None


def rumpf_surface_tension(c_over_cmax, p_silo=_PEA):
    """γ [N/m] that pea_silo's Rumpf mapping gives at c/c_max (the first reading)."""
    _, gamma = materials.rumpf_surface_tension(c_over_cmax * p_silo.cohesion_max_Pa, p_silo.grain_diameter_m,
                                               1.0 - SOLID_FRACTION_ESTIMATE, p_silo.contact_angle_deg)
    return gamma


# --------------------------------------------------------------------------------------
# one run
# --------------------------------------------------------------------------------------
def run_params(run) -> PeaCohesionTestParams:
    return PeaCohesionTestParams.from_stored(dict(run.params))


def shear_record(run) -> dict:
    """The shear of one run: strain γ, τ = σ_xz, σ_n = −σ_zz [Pa] and the solid fraction
    on the samples after the shear started; and the same τ from ``utils.getStress``."""
    a, ts = run.attrs, run.time_series
    t = np.asarray(ts["time"].data, float)
    sel = t >= float(a["shear_start_time_s"]) - 1e-12
    s = np.asarray(ts["stress"].data, float)[sel]
    sy = np.asarray(ts["stress_yade"].data, float)[sel]
    out = dict(t=t[sel], strain=np.asarray(ts["shear_strain"].data, float)[sel], tau=s[:, 0, 2],
               sigma_n=-s[:, 2, 2], tau_yade=sy[:, 0, 2],
               solid_fraction=np.asarray(ts["solid_fraction"].data, float)[sel])
    if "liquid_bridges" in ts:
        out["bridges"] = np.asarray(ts["liquid_bridges"].data, float)[sel]
    return out


def analyze_run(run) -> dict:
    """The numbers of one shear test (the keys of :data:`CASE_KEYS`)."""
    p = run_params(run)
    a = run.attrs
    r = shear_record(run)
    steady = r["strain"] >= float(a["steady_from_strain"])
    if steady.sum() < N_BLOCKS:
        raise ValueError(f"{run.path or run.state_id}: {int(steady.sum())} samples in the steady window (strain >= "
                         f"{a['steady_from_strain']}); record more often or shear further")
    tau, tau_se = block_mean_se(r["tau"][steady])
    sig, sig_se = block_mean_se(r["sigma_n"][steady])
    k, peak = running_peak(r["strain"], r["tau"], PEAK_WINDOW_STRAIN)
    near = (r["strain"] >= r["strain"][k]) & (r["strain"] <= r["strain"][k] + PEAK_WINDOW_STRAIN)
    out = dict(state_id=run.state_id, level=run.settings.get("level"), seed=p.seed,
               surface_tension_N_per_m=p.surface_tension_N_per_m,
               bridges_formed=p.bridges_formed if p.wet else "none", normal_stress_target_Pa=p.normal_stress_Pa,
               n_grains=p.n_grains, inertial_number=p.inertial_number,
               steady_shear_stress_Pa=tau, steady_shear_stress_se_Pa=tau_se, steady_normal_stress_Pa=sig,
               steady_normal_stress_se_Pa=sig_se, steady_friction_coefficient=tau / sig if sig > 0 else None,
               peak_shear_stress_Pa=peak, peak_normal_stress_Pa=float(r["sigma_n"][near].mean()),
               solid_fraction_compacted=float(a["solid_fraction_compacted"]),
               steady_solid_fraction=float(r["solid_fraction"][steady].mean()),
               stale_shear_bias_Pa=float(np.mean(r["tau_yade"][steady] - r["tau"][steady])),
               mean_liquid_bridges=float(r["bridges"][steady].mean()) if "bridges" in r else 0.0,
               cpu_time_s=float(a["cpu_time_s"]), particle_steps=int(a["particle_steps"]),
               particle_steps_per_s=float(a["particle_steps_per_s"]))
    return out


# --------------------------------------------------------------------------------------
# summary
# --------------------------------------------------------------------------------------
def _protocol(case) -> str:
    """The case's bridge protocol ("none" for a dry test; a stored case from before the
    protocol was a parameter had its bridges on from the start)."""
    if case["surface_tension_N_per_m"] == 0:
        return "none"
    return case.get("bridges_formed") or "before_compaction"


def cohesion_curve(cases) -> list:
    """One entry per (bridge protocol, surface tension): the Mohr–Coulomb fits of the
    steady and of the peak strength over its runs (None with a note when it has fewer
    than 3 normal stresses).  Dry tests are one entry of protocol "none"."""
    by_g = {}
    for c in cases:
        by_g.setdefault((_protocol(c), c["surface_tension_N_per_m"]), []).append(c)
    out = []
    for key in sorted(by_g, key=lambda k: (k[1], k[0])):
        proto, g = key
        sel = by_g[key]
        entry = dict(surface_tension_N_per_m=g, bridges_formed=proto, n_runs=len(sel),
                     seeds=sorted({c["seed"] for c in sel}),
                     normal_stresses_Pa=sorted({c["normal_stress_target_Pa"] for c in sel}),
                     cpu_time_s=float(sum(c["cpu_time_s"] for c in sel)), steady=None, peak=None, note="")
        try:
            entry["steady"] = mohr_coulomb_fit([c["steady_normal_stress_Pa"] for c in sel],
                                               [c["steady_shear_stress_Pa"] for c in sel],
                                               [c["steady_shear_stress_se_Pa"] for c in sel])
            entry["peak"] = mohr_coulomb_fit([c["peak_normal_stress_Pa"] for c in sel],
                                             [c["peak_shear_stress_Pa"] for c in sel])
        except ValueError as e:
            entry["note"] = str(e)
        out.append(entry)
    return out


def calibration(curve, envelope="steady") -> dict:
    """The summary's ``cohesion_calibration``: the curve c(γ) (``envelope`` strength),
    the γ that gives c/c_max × c_max at each silo sweep point (with its SE; None
    outside the measured range), the bulk cohesion the Rumpf γ gives, and the same
    calibration read on the tensile strength c/μ (``calibrated_tensile``: the quantity
    Rumpf's relation is about)."""
    pts = [e for e in curve if e[envelope] is not None]
    g = [e["surface_tension_N_per_m"] for e in pts]
    c = [e[envelope]["c"] for e in pts]
    se = [e[envelope]["c_se"] for e in pts]
    ts = [e[envelope]["tensile_strength"] for e in pts]
    ts_se = [e[envelope]["tensile_strength_se"] for e in pts]
    out = dict(envelope=envelope, gamma_N_per_m=g, bulk_cohesion_Pa=c, bulk_cohesion_se_Pa=se,
               friction_coefficient=[e[envelope]["mu"] for e in pts], tensile_strength_Pa=ts,
               tensile_strength_se_Pa=ts_se, calibrated={}, calibrated_se={}, calibrated_tensile={},
               calibrated_tensile_se={}, rumpf={},
               cpu_time_s=float(sum(e["cpu_time_s"] for e in curve)), n_runs=int(sum(e["n_runs"] for e in curve)))
    if len(pts) < 2:
        out["note"] = "fewer than two surface tensions with a Mohr-Coulomb fit: no calibration"
        return out
    ok_t = [k for k, v in enumerate(ts) if v is not None]
    for cr in SILO_SWEEP_C_OVER_CMAX:
        key = f"{cr:g}"
        target = cr * _PEA.cohesion_max_Pa
        out["calibrated"][key], out["calibrated_se"][key] = calibrate_surface_tension(g, c, se, target)
        if len(ok_t) >= 2:
            out["calibrated_tensile"][key], out["calibrated_tensile_se"][key] = calibrate_surface_tension(
                [g[k] for k in ok_t], [ts[k] for k in ok_t], [ts_se[k] for k in ok_t], target)
        g_r = rumpf_surface_tension(cr)
        inside = min(g) <= g_r <= max(g)
        c_r = float(np.interp(g_r, g, c)) if inside else None
        t_r = float(np.interp(g_r, [g[k] for k in ok_t], [ts[k] for k in ok_t])) if inside and len(ok_t) >= 2 else None
        out["rumpf"][key] = dict(gamma_N_per_m=g_r, target_cohesion_Pa=target, bulk_cohesion_Pa=c_r,
                                 ratio=None if c_r is None else c_r / target, tensile_strength_Pa=t_r,
                                 tensile_ratio=None if t_r is None else t_r / target)
    return out


def protocol_curve(curve, protocol) -> list:
    """The entries of ``curve`` that make the c(γ) of one bridge protocol: the dry ones
    (protocol-free: no bridges) and that protocol's."""
    return [e for e in curve if e["bridges_formed"] in ("none", protocol)]


def calibrations(curve) -> tuple:
    """(adopted protocol, its calibration, {protocol: calibration}) of a curve: the
    adopted one is :data:`ADOPTED_PROTOCOL` when it has a calibration, else the first
    protocol that has one (the curve of the dry tests alone when none has)."""
    protocols = sorted({e["bridges_formed"] for e in curve} - {"none"})
    by = {pr: calibration(protocol_curve(curve, pr)) for pr in protocols}
    usable = [pr for pr in protocols if any(v is not None for v in by[pr]["calibrated"].values())]
    adopted = ADOPTED_PROTOCOL if ADOPTED_PROTOCOL in usable else (usable[0] if usable else
                                                                  (protocols[0] if protocols else "none"))
    cal = dict(by[adopted]) if adopted in by else calibration(protocol_curve(curve, "none"))
    cal["bridges_formed"] = adopted
    return adopted, cal, by


def _fmt(x, f=".0f"):
    return "n/a" if x is None else format(x, f)


def report_rows(curve, cal, by_protocol=None) -> list:
    """Report rows: the bulk cohesion of every (protocol, γ) entry, the calibrated γ of
    the adopted protocol (``cal``) with the other protocols' beside it in the note, and
    the DEM's cohesion at Rumpf's γ for c_max."""
    by_protocol = by_protocol or {}
    adopted = cal.get("bridges_formed", ADOPTED_PROTOCOL)
    rows = []
    for e in curve:
        g, proto = e["surface_tension_N_per_m"], e["bridges_formed"]
        fit = e["steady"]
        name = "dry packing (no bridges)" if g == 0 else f"γ = {g:g} N/m, {PROTOCOL_NAMES.get(proto, proto)}"
        tag = "" if proto in ("none", adopted) else f"_{proto}"
        if fit is None:
            rows.append(row(f"bulk cohesion c of the DEM material, {name} [Pa]", None, None,
                            ours_text=f"no fit: {e['note']}", headline=f"bulk_cohesion_g{g:g}{tag}"))
            continue
        zero = abs(fit["c"]) <= ZERO_COHESION_SE * fit["c_se"]
        note = (f"μ = {fit['mu']:.3f} ± {fit['mu_se']:.3f}; {e['n_runs']} runs at "
                f"{', '.join(f'{s:g}' for s in e['normal_stresses_Pa'])} Pa; peak envelope c = "
                f"{_fmt(e['peak']['c'] if e['peak'] else None)} Pa")
        if g == 0:
            note = (f"known answer c = 0: {'zero' if zero else 'NOT zero'} within {ZERO_COHESION_SE:g} SE; " + note)
        rows.append(row(f"bulk cohesion c of the DEM material (Mohr–Coulomb intercept, steady shear), {name} [Pa]",
                        None, fit["c"], ours_text=f"{fit['c']:.0f} ± {fit['c_se']:.0f} Pa",
                        headline=f"bulk_cohesion_g{g:g}{tag}",
                        note=note))
    for key, r in cal.get("rumpf", {}).items():
        cr = float(key)
        gamma = cal["calibrated"].get(key)
        gse = cal["calibrated_se"].get(key)
        text = (f"γ = {gamma:.3g} ± {gse:.2g} N/m (Rumpf: {r['gamma_N_per_m']:.3g} N/m)" if gamma is not None
                else f"outside the measured c(γ) (Rumpf: {r['gamma_N_per_m']:.3g} N/m)")
        others = []
        for pr, oc in sorted(by_protocol.items()):
            if pr == adopted:
                continue
            og = oc.get("calibrated", {}).get(key)
            others.append(f"{PROTOCOL_NAMES.get(pr, pr)}: "
                          + ("outside its measured c(γ)" if og is None else f"γ = {og:.3g} N/m"))
        rows.append(row(f"surface tension that gives the DEM c = {cr:g} c_max = {r['target_cohesion_Pa']:.0f} Pa [N/m]",
                        None, gamma, ours_text=text, headline=f"calibrated_gamma_c{cr:g}",
                        note=(f"{PROTOCOL_NAMES.get(adopted, adopted)}; the pea_silo sweep at the calibrated bridges "
                              "sets bridge_surface_tension_N_per_m to it"
                              + (f"; the other protocol, {'; '.join(others)}" if others else ""))))
    r = cal.get("rumpf", {}).get("1")
    if r is not None:
        rows.append(row("bulk cohesion of the DEM at Rumpf's γ for c_max (what c_max should have been) [Pa]",
                        PAPER["c_max"], r["bulk_cohesion_Pa"],
                        ours_text=("outside the measured c(γ)" if r["bulk_cohesion_Pa"] is None else
                                   f"{r['bulk_cohesion_Pa']:.0f} Pa at γ = {r['gamma_N_per_m']:.3g} N/m "
                                   f"({r['ratio']:.2f} × c_max)"),
                        headline="rumpf_cohesion_at_cmax",
                        resolved=r["bulk_cohesion_Pa"] is not None,
                        not_resolved_why="c(γ) was not measured up to Rumpf's γ for c_max (no Mohr–Coulomb fit "
                                         "there)",
                        note=(f"{PROTOCOL_NAMES.get(adopted, adopted)}; Rumpf's relation (ε = 0.40) maps c_max to "
                              "this γ in pea_silo; the ratio is how far the DEM material is from the cohesion it was "
                              "meant to have")))
    return rows


def summarize(cases) -> Summary:
    """summary.json's numbers (the per-run table, the curve, ``cohesion_calibration`` of
    the adopted bridge protocol and ``cohesion_calibration_by_protocol``, the cost) and
    the report rows."""
    cases = sorted(cases, key=lambda c: (c["surface_tension_N_per_m"], _protocol(c), c["normal_stress_target_Pa"],
                                         c["seed"]))
    curve = cohesion_curve(cases)
    adopted, cal, by_protocol = calibrations(curve)
    numbers = dict(cases=[{k: c.get(k) for k in CASE_KEYS} for c in cases], cohesion_curve=curve,
                   cohesion_calibration=cal, cohesion_calibration_by_protocol=by_protocol,
                   cost=dict(cpu_time_s=float(sum(c["cpu_time_s"] for c in cases)), n_runs=len(cases),
                             cpu_time_per_run_s=float(np.mean([c["cpu_time_s"] for c in cases])) if cases else None,
                             host_cores=os.cpu_count()))
    return Summary(numbers=numbers, report=report_rows(curve, cal, by_protocol))


def calibrated_sweep_table(cal, seeds=(1, 2, 3), reading="calibrated") -> str:
    """The text of ``yade_scripts/tables/pea_silo.calibrated_sweep.table``: the pea silo's
    capillary sweep (its c/c_max points, 3 seeds, the reference level's run rules) with
    the bridge surface tension set to the calibrated γ of ``cal`` (the summary's
    ``cohesion_calibration``; ``reading``: "calibrated" for the Mohr–Coulomb intercept,
    "calibrated_tensile" for the tensile-strength reading).  Points whose target lies
    outside the measured c(γ) are listed as comments.  ValueError naming ``cal`` when
    no point is calibrated."""
    gam = cal.get(reading) or {}
    lines = [f"# pea_silo capillary sweep at the bridges calibrated against the DEM's bulk cohesion ({reading} of",
             "# pea_cohesion_test: the surface tension whose Mohr-Coulomb "
             + ("intercept" if reading == "calibrated" else "tensile strength c/mu") + " is c/c_max x 10.6 kPa).",
             "# Written by analysis.pea_cohesion_test.calibrated_sweep_table from the stored calibration; the Rumpf",
             "# reading stays in pea_silo.reference.table.",
             "# Run: ./run_all.sh --study calibrated_sweep --only pea_silo -j 2 --out DIR [--store-study]",
             "bridge_surface_tension_N_per_m  cohesion_over_cmax  seed  bed_height_m  description          level"]
    n = 0
    for key in sorted(gam, key=float):
        g = gam[key]
        if g is None:
            lines.append(f"# c/c_max = {key}: outside the measured c(gamma), not calibrated")
            continue
        for s in seeds:
            desc = f"cal_c{float(key):g}_s{s}"
            lines.append(f"{g:<31.6g} {key:<19} {s:<5} {'0.23':<13} {desc:<20} reference")
            n += 1
    if n == 0:
        raise ValueError(f"cal: no c/c_max point has a calibrated surface tension ({reading})")
    return "\n".join(lines) + "\n"
