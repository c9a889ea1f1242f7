"""soybean_silo analysis: discharge time, wall pressure per height band, overpressure
coefficient γ, mass flow index (MFI) — pure functions — and :func:`analyze`, which
reads every completed run of ``out_root/soybean_silo/runs/*.h5`` and writes
``summary.json`` and the figures.

Seed 001 (001_6967025af02fcafe.txt): discharge ≈ 8 s without tube, ≈ 11 s with tube;
γ = P_nd / P_ns ≈ 1.18 without, ≈ 1.32 with the tube, both maximal at the band H2
(H_z = 80 mm, the top of the cone); mass flow without tube (MFI > 0.3 between 2 and
5 s), funnel flow with the tube (MFI < 0.3 throughout).
"""
from __future__ import annotations

import glob
import json
import math
import os
from dataclasses import dataclass

import numpy as np

from analysis import discharge, io

SCENARIO = "soybean_silo"
MFI_THRESHOLD = 0.3          # mass flow above, funnel flow below (seed 001, after eq. 8)
DISCHARGE_FRACTION = 0.95    # "discharge time" = time at which this fraction of the bed has left
CLOG_PAUSE_FRACTION = 0.25   # outflow paused longer than this fraction of the recorded discharge: clogged
INTERMITTENT_PAUSE_FRACTION = 0.1   # ... longer than this: intermittent (arches forming and breaking)
PAPER = dict(discharge_time_s={False: 8.0, True: 11.0}, gamma={False: 1.18, True: 1.32},
             regime={False: "mass", True: "funnel"}, gamma_band_height_m=0.08)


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


def moving_average(t, y, window_s: float):
    """Centred running mean of ``y`` (n, k) over ``window_s`` [s] of the (uniform or
    not) time axis ``t`` [s]; returns an array of the shape of ``y``."""
    t = np.asarray(t, float)
    y = _finite_2d("y", y)
    if window_s <= 0:
        return y.copy()
    c = np.vstack([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0)])
    lo = np.searchsorted(t, t - 0.5 * window_s, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s, side="right")
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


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
    P = moving_average(t, pressure, smooth_s)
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


def analyse_run(rec) -> dict:
    """Headline numbers and the curves of one run record.  A run of a symmetry sector
    (``sector_deg`` < 360) reports masses and flow rates for the whole silo (its own
    divided by sector_deg / 360); times, pressures and the MFI are its own."""
    p = rec.params
    a = rec.attrs
    sector_deg = float(p.get("sector_deg", 360.0))   # run files made before the sector existed: whole silo
    whole = 360.0 / sector_deg
    phases = {ph["name"]: ph for ph in json.loads(a["phases"])} if isinstance(a["phases"], str) else \
        {ph["name"]: ph for ph in a["phases"]}
    t_open = float(a["outlet_open_time_s"])
    t = rec.time
    P = rec.series("wall_pressure")
    st = phases["static"]
    p_ns = static_pressure(t, P, st["t_start_s"], st["t_end_s"])
    p_nd = dynamic_max_pressure(t, P, t_open)
    op = overpressure_coefficient(p_ns, p_nd)
    tt, mm = discharge.cumulative_discharge(rec.fields["exit_time"].data, rec.fields["exit_mass"].data, t_open)
    dt_ = discharge_time(tt, mm, float(a["bed_mass_kg"]))
    f = rec.fields
    heights = mfi_heights(p)
    ts, mfi, mfi_h, vw, vc = mfi_time_series(f["slice_time"].data, f["slice_offset"].data,
                                             f["slice_pos"].data, f["slice_vel"].data,
                                             0.5 * p["silo_diameter_m"], heights)
    use = (ts >= t_open + 0.2) & np.isfinite(mfi)
    mfi_mean = float(np.mean(mfi[use])) if use.any() else float("nan")
    edges = f["band_edges"].data
    s_cg = float(p["coarse_grain_factor"])
    d_eq = equivalent_diameter(float(a["clump_mass_kg"]) / p["density_kg_m3"])
    T_s1 = beverloo_time_to_grain_size(dt_.time_s, p["outlet_diameter_m"], d_eq, d_eq / s_cg) \
        if math.isfinite(dt_.time_s) else float("nan")
    return dict(
        tube=bool(p["tube"]), level=rec.settings.get("level"), state_id=rec.state_id,
        coarse_grain_factor=p["coarse_grain_factor"], n_clumps=int(a["n_clumps"]),
        sector_deg=sector_deg,
        discharge_time_s=dt_.time_s, discharge_time_extrapolated=dt_.extrapolated,
        discharge_fraction=dt_.fraction, flow_rate_kg_per_s=whole * dt_.flow_rate_kg_per_s,
        clump_equivalent_diameter_m=d_eq, discharge_time_beverloo_seed_grains_s=T_s1,
        overpressure_coefficient=op.gamma, gamma_per_band=op.gamma_per_band.tolist(),
        band_of_max_static=op.band_of_max_static, band_of_max_gamma=op.band_of_max_gamma,
        max_static_wall_pressure_Pa=float(p_ns.max()), static_pressure_Pa=p_ns.tolist(),
        dynamic_max_pressure_Pa=p_nd.tolist(),
        band_centres_m=(0.5 * (edges[:-1] + edges[1:])).tolist(),
        mfi_mean=mfi_mean, flow_regime=flow_regime(mfi_mean) if math.isfinite(mfi_mean) else "undetermined",
        bed_mass_kg=whole * float(a["bed_mass_kg"]), discharged_mass_kg=whole * float(mm[-1]),
        recorded_discharge_s=float(t[-1] - t_open), blocked=bool(a["blocked"]),
        discharged_clumps=int(len(rec.fields["exit_time"].data)),
        longest_outflow_pause_s=longest_outflow_pause(rec.fields["exit_time"].data, t_open, float(t[-1])),
        outlet_state=outlet_state(longest_outflow_pause(rec.fields["exit_time"].data, t_open, float(t[-1])),
                                  float(t[-1] - t_open)),
        settled_heap_angle_deg=float(a["settled_heap_angle_deg"]),
        fill_mode=str(a.get("fill_mode", p.get("fill_mode", "lattice"))),
        tubular_filling=bool(a.get("tubular_filling", False)),
        pour_rate_achieved_kg_s=float(a.get("pour_rate_achieved_kg_s", float("nan"))),
        fill_time_s=float(a["pour_last_batch_s"] - a["pour_start_s"]) if "pour_last_batch_s" in a else float("nan"),
        fill_complete=bool(a.get("fill_complete", True)),
        cpu_time_s=float(a["cpu_time_s"]), particle_steps=int(a["particle_steps"]),
        particle_steps_per_s=float(a["particle_steps_per_s"]), n_steps=int(a["n_steps"]),
        timestep_s=float(a["timestep_s"]),
        _curves=dict(t=t - t_open, P=P, td=tt, md=whole * mm, ts=ts - t_open, mfi=mfi, mfi_h=mfi_h, heights=heights,
                     slice_offset=f["slice_offset"].data, slice_pos=f["slice_pos"].data,
                     slice_vel=f["slice_vel"].data,
                     slice_layer=np.floor(f["initial_positions"].data[f["slice_index"].data, 2]
                                          / float(a["layer_thickness_m"])).astype(int),
                     silo=(p["silo_diameter_m"], p["silo_height_m"], p["outlet_diameter_m"], p["hopper_angle_deg"]),
                     tube=(p["tube_diameter_m"], p["tube_outlet_clearance_m"]) if p["tube"] else None),
    )


def _verdict(ours, paper, tol):
    if ours is None or (isinstance(ours, float) and not math.isfinite(ours)):
        return "not reproduced", "n/a"
    diff = ours - paper
    return ("reproduced" if abs(diff) <= tol else "not reproduced"), round(diff, 3)


def report_rows(cases: list) -> list:
    """Paper value vs ours for every headline number."""
    rows = []
    by = {c["tube"]: c for c in cases}
    for tube in (False, True):
        c = by.get(tube)
        name = "with tube" if tube else "without tube"
        if c is None:
            for q in ("discharge time [s]", "overpressure coefficient γ", "flow regime"):
                rows.append(dict(quantity=f"{q}, {name}", paper=str(PAPER["regime"][tube]) if q == "flow regime" else
                                 (PAPER["discharge_time_s"][tube] if "time" in q else PAPER["gamma"][tube]),
                                 ours="not run", difference="n/a", tolerance="", verdict="not reproduced"))
            continue
        state = c.get("outlet_state", "flowing")
        if state != "flowing":
            rows.append(dict(quantity=f"outlet flow during the recorded discharge, {name}",
                             paper="continuous (Figs. 7-8)",
                             ours=f"{state}: {c['discharged_clumps']} clumps out, outflow paused up to "
                                  f"{c['longest_outflow_pause_s']:.2f} of {c['recorded_discharge_s']:.2f} s",
                             difference="", tolerance="",
                             verdict=f"not reproduced (γ, MFI and the flow rate below are those of {'a' if state == 'clogged' else 'an'} {state} outlet)"))
        T = c["discharge_time_s"]
        v, d = _verdict(T, PAPER["discharge_time_s"][tube], 0.25 * PAPER["discharge_time_s"][tube])
        rows.append(dict(quantity=f"discharge time ({100 * c['discharge_fraction']:.0f} % out) [s], {name}"
                         + (" (extrapolated)" if c["discharge_time_extrapolated"] else ""),
                         paper=PAPER["discharge_time_s"][tube], ours=round(T, 3) if math.isfinite(T) else "NaN",
                         difference=d, tolerance="±25 %", verdict=v))
        if c["coarse_grain_factor"] != 1.0:
            T1 = c["discharge_time_beverloo_seed_grains_s"]
            v, d = _verdict(T1, PAPER["discharge_time_s"][tube], 0.25 * PAPER["discharge_time_s"][tube])
            rows.append(dict(quantity=f"discharge time [s], {name}, coarse clumps (x{c['coarse_grain_factor']:g}) "
                             "rescaled to the seed's grains by Beverloo (k = 1.5)",
                             paper=PAPER["discharge_time_s"][tube], ours=round(T1, 3) if math.isfinite(T1) else "NaN",
                             difference=d, tolerance="±25 %", verdict=v))
        g = c["overpressure_coefficient"]
        v, d = _verdict(g, PAPER["gamma"][tube], 0.1)
        rows.append(dict(quantity=f"overpressure coefficient γ, {name}", paper=PAPER["gamma"][tube],
                         ours=round(g, 3), difference=d, tolerance="±0.10", verdict=v))
        bc = c["band_centres_m"][c["band_of_max_static"]]
        rows.append(dict(quantity=f"height of the band of max. static pressure [m], {name}",
                         paper=PAPER["gamma_band_height_m"], ours=round(bc, 3),
                         difference=round(bc - PAPER["gamma_band_height_m"], 3), tolerance="same band",
                         verdict="reproduced" if abs(bc - PAPER["gamma_band_height_m"]) < 1e-6 else "not reproduced"))
        rows.append(dict(quantity=f"flow regime (mean MFI {c['mfi_mean']:.3g}), {name}",
                         paper=PAPER["regime"][tube], ours=c["flow_regime"], difference="",
                         tolerance="same regime",
                         verdict="reproduced" if c["flow_regime"] == PAPER["regime"][tube] else "not reproduced"))
        rows.append(dict(quantity=f"settled heap angle [deg], {name} ({c['fill_mode']} fill)",
                         paper="angle of repose (not given)", ours=round(c["settled_heap_angle_deg"], 1),
                         difference="", tolerance="", verdict="no paper value"))
        rows.append(dict(quantity=f"max. static wall pressure [Pa], {name}", paper="(Fig. 18/19, not tabulated)",
                         ours=round(c["max_static_wall_pressure_Pa"], 1), difference="", tolerance="",
                         verdict="no paper value"))
        if state != "flowing":   # discharge numbers of a clogged outlet are no reproduction
            for r in rows:
                q = r["quantity"]
                if f", {name}" in q and (q.startswith("discharge time") or q.startswith("overpressure")
                                         or q.startswith("flow regime")) and r["verdict"] == "reproduced":
                    r["verdict"] = f"not reproduced ({state} outlet)"
    if False in by and True in by and all(math.isfinite(by[k]["discharge_time_s"]) for k in by):
        ratio = by[True]["discharge_time_s"] / by[False]["discharge_time_s"]
        v, d = _verdict(ratio, 11.0 / 8.0, 0.2)
        rows.append(dict(quantity="discharge time ratio tube / no tube", paper=round(11 / 8, 3), ours=round(ratio, 3),
                         difference=d, tolerance="±0.2", verdict=v))
    return rows


def analyze(out_root: str) -> dict:
    """Read every completed soybean_silo run under ``out_root``, write summary.json and
    the figures, return the summary.  With runs of several levels, the finest level
    present (full > quick > smoke) gives the cases."""
    from analysis.figures import soybean_silo as figs

    paths = sorted(glob.glob(os.path.join(out_root, SCENARIO, "runs", "*.h5")))
    recs = []
    for path in paths:
        try:
            recs.append(io.read_run(path, scenario=SCENARIO))
        except io.RunFileError:
            continue
    if not recs:
        raise ValueError(f"out_root: no completed {SCENARIO} run under {out_root}")
    order = {"smoke": 0, "quick": 1, "full": 2}
    level = max((r.settings.get("level", "smoke") for r in recs), key=lambda l: order.get(l, -1))
    recs = [r for r in recs if r.settings.get("level") == level]
    cases_full = [analyse_run(r) for r in recs]
    # one case per tube setting: the one with the finest grains, then the latest
    chosen = {}
    for c in sorted(cases_full, key=lambda c: -c["coarse_grain_factor"]):
        chosen[c["tube"]] = c
    cases_full = [chosen[k] for k in sorted(chosen)]
    fig_dir = os.path.join(out_root, SCENARIO, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    figures = figs.all_figures(cases_full, fig_dir)
    cases = [{k: v for k, v in c.items() if not k.startswith("_")} for c in cases_full]
    cpu = float(sum(c["cpu_time_s"] for c in cases))
    steps = float(sum(c["particle_steps"] for c in cases))
    summary = dict(
        scenario=SCENARIO, level=level, cases=io.json_safe(cases), cpu_time_s=cpu,
        particle_steps_per_s=steps / cpu if cpu > 0 else 0.0,
        clump_steps_per_s=steps / cpu if cpu > 0 else 0.0,
        sphere_steps_per_s=4 * steps / cpu if cpu > 0 else 0.0,
        particle_note="particles are clumps (4 spheres each); particle_steps_per_s counts clump-steps",
        figures=[os.path.relpath(f, out_root) for f in figures],
        report=io.json_safe(report_rows(cases)),
    )
    io.write_json(os.path.join(out_root, SCENARIO, "summary.json"), summary)
    return summary
