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
from analysis.scenario import Headline, Summary
from analysis.timeseries import moving_average
from silolib.params import LEVELS
from silolib.params.soybean_silo import SoybeanSiloParams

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


def _measure(rec) -> dict:
    """Everything :func:`analyze_run` and :func:`curves` take from one run record."""
    p, a, f = rec.params, rec.attrs, rec.fields
    t_open = float(a["outlet_open_time_s"])
    t = rec.time
    pressure = rec.series("wall_pressure")
    st = _phases(a)["static"]
    p_ns = static_pressure(t, pressure, st["t_start_s"], st["t_end_s"])
    p_nd = dynamic_max_pressure(t, pressure, t_open)
    tt, mm = discharge.cumulative_discharge(f["exit_time"].data, f["exit_mass"].data, t_open)
    heights = mfi_heights(p)
    ts, mfi, mfi_h, _, _ = mfi_time_series(f["slice_time"].data, f["slice_offset"].data,
                                           f["slice_pos"].data, f["slice_vel"].data,
                                           0.5 * p["silo_diameter_m"], heights)
    return dict(t_open=t_open, t=t, pressure=pressure, p_ns=p_ns, p_nd=p_nd, td=tt, md=mm,
                heights=heights, ts=ts, mfi=mfi, mfi_h=mfi_h)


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
    edges = f["band_edges"].data
    s_cg = float(p["coarse_grain_factor"])
    d_eq = equivalent_diameter(float(a["clump_mass_kg"]) / p["density_kg_m3"])
    T_s1 = beverloo_time_to_grain_size(dt_.time_s, p["outlet_diameter_m"], d_eq, d_eq / s_cg, k=BEVERLOO_K) \
        if math.isfinite(dt_.time_s) else float("nan")
    exits = f["exit_time"].data
    recorded = float(t[-1] - t_open)
    pause = longest_outflow_pause(exits, t_open, float(t[-1]))
    return dict(
        tube=bool(p["tube"]), level=rec.settings.get("level"), state_id=rec.state_id,
        coarse_grain_factor=p["coarse_grain_factor"], n_clumps=int(a["n_clumps"]),
        sector_deg=sector_deg,
        discharge_time_s=dt_.time_s, discharge_time_extrapolated=dt_.extrapolated,
        discharge_fraction=dt_.fraction, flow_rate_kg_per_s=whole * dt_.flow_rate_kg_per_s,
        clump_equivalent_diameter_m=d_eq, discharge_time_beverloo_seed_grains_s=T_s1,
        overpressure_coefficient=op.gamma, gamma_per_band=op.gamma_per_band.tolist(),
        band_of_max_static=op.band_of_max_static, band_of_max_gamma=op.band_of_max_gamma,
        max_static_wall_pressure_Pa=float(m["p_ns"].max()), static_pressure_Pa=m["p_ns"].tolist(),
        dynamic_max_pressure_Pa=m["p_nd"].tolist(),
        band_centres_m=(0.5 * (edges[:-1] + edges[1:])).tolist(),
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
    )


def curves(rec) -> dict:
    """The series of one run that the figures draw (times from the opening [s]): wall
    pressure per band ``t``, ``P`` [Pa]; discharged mass ``td``, ``md`` [kg] (whole
    silo); MFI ``ts``, ``mfi``, ``mfi_h`` (per cell row at ``heights`` [m]); the
    central-slice snapshots ``slice_offset``, ``slice_pos`` [m], ``slice_vel`` [m/s],
    ``slice_layer`` (initial layer of each clump); the outline ``silo`` (D, H, D_o [m],
    hopper angle [deg]) and ``tube`` (D_t, bottom clearance [m]) or None."""
    p, a, f = rec.params, rec.attrs, rec.fields
    m = _measure(rec)
    whole = 360.0 / _sector_deg(p)
    t_open = m["t_open"]
    return dict(t=m["t"] - t_open, P=m["pressure"], td=m["td"], md=whole * m["md"], ts=m["ts"] - t_open,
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
    (in the order of :data:`silolib.params.LEVELS`), and of those one per tube setting —
    the finest grains (smallest coarse_grain_factor), the later one (in the order given)
    among equal factors — sorted without the tube first."""
    if not cases:
        raise ValueError("cases: no soybean_silo case to summarize")
    rank = {lv: i for i, lv in enumerate(LEVELS)}
    level = max((c.get("level") or "smoke" for c in cases), key=lambda lv: rank.get(lv, -1))
    chosen = {}
    for c in sorted((c for c in cases if c.get("level") == level), key=lambda c: -c["coarse_grain_factor"]):
        chosen[c["tube"]] = c
    return level, [chosen[k] for k in sorted(chosen)]


def _tube_name(tube: bool) -> str:
    return "with tube" if tube else "without tube"


def _key(tube: bool) -> str:
    return "tube" if tube else "no_tube"


def case_rows(c: dict) -> list:
    """Report rows of one case (one tube setting)."""
    tube = c["tube"]
    name, k = _tube_name(tube), _key(tube)
    T_paper = PAPER[f"discharge_time_{k}_s"]
    state = c.get("outlet_state", "flowing")
    flowing = state == "flowing"
    rows = [P.row(f"outlet flow during the recorded discharge, {name}", PAPER["outlet_flows"], None,
                  headline=f"outlet_flow_{k}", holds=flowing,
                  ours_text=f"{state}: {c['discharged_clumps']} clumps out, outflow paused up to "
                            f"{c['longest_outflow_pause_s']:.2f} of {c['recorded_discharge_s']:.2f} s")]
    discharge_rows = []
    T = c["discharge_time_s"]
    discharge_rows.append(P.row(
        f"discharge time ({100 * c['discharge_fraction']:.0f} % out) [s], {name}"
        + (" (extrapolated)" if c["discharge_time_extrapolated"] else ""), T_paper, T,
        headline=f"discharge_time_{k}",
        note=f"clumps x{c['coarse_grain_factor']:g} the seed's size" if
        c["coarse_grain_factor"] != _DEFAULTS.coarse_grain_factor else ""))
    if c["coarse_grain_factor"] != _DEFAULTS.coarse_grain_factor:
        discharge_rows.append(P.row(
            f"discharge time [s], {name}, coarse clumps (x{c['coarse_grain_factor']:g}) "
            f"rescaled to the seed's grains by Beverloo (k = {BEVERLOO_K:g})", T_paper,
            c["discharge_time_beverloo_seed_grains_s"], headline=f"discharge_time_beverloo_{k}",
            note="Beverloo's k is itself uncertain (1.3-2.9 in the literature)"))
    discharge_rows.append(P.row(f"overpressure coefficient γ, {name}", PAPER[f"gamma_{k}"],
                                c["overpressure_coefficient"], headline=f"gamma_{k}"))
    regime = PAPER[f"regime_{k}"]
    expected = "funnel" if tube else "mass"
    mfi = c["mfi_mean"]
    mfi_text = f"{mfi:.3g}" if P.finite_number(mfi) is not None else "nan"
    discharge_rows.append(P.row(f"flow regime (mean MFI {mfi_text}), {name}", regime, None,
                                headline=f"flow_regime_{k}", ours_text=c["flow_regime"],
                                holds=None if c["flow_regime"] == "undetermined" else c["flow_regime"] == expected))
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
                      note=f"band H{c['band_of_max_static'] + 1}"))
    rows.append(P.row(f"settled heap angle [deg], {name} ({c['fill_mode']} fill)", PAPER["heap_of_repose"],
                      None, headline=f"heap_angle_{k}", ours_text=f"{c['settled_heap_angle_deg']:.1f} deg",
                      holds=c["settled_heap_angle_deg"] >= HEAP_MIN_DEG))
    rows.append(P.row(f"max. static wall pressure [Pa], {name}", None, c["max_static_wall_pressure_Pa"],
                      headline=f"max_static_pressure_{k}", note="seed Figs. 18-19 show it, not tabulated"))
    return rows


def missing_case_rows(tube: bool) -> list:
    """Rows of a tube setting that was not run (its paper values, ours 'not run')."""
    name, k = _tube_name(tube), _key(tube)
    return [P.row(f"discharge time [s], {name}", PAPER[f"discharge_time_{k}_s"], None,
                  headline=f"discharge_time_{k}", ours_text="not run"),
            P.row(f"overpressure coefficient γ, {name}", PAPER[f"gamma_{k}"], None,
                  headline=f"gamma_{k}", ours_text="not run"),
            P.row(f"flow regime, {name}", PAPER[f"regime_{k}"], None, headline=f"flow_regime_{k}",
                  ours_text="not run")]


def report_rows(cases: list) -> list:
    """Paper value vs ours for every headline of the base cases (:func:`base_cases`)."""
    rows = []
    by = {c["tube"]: c for c in cases}
    for tube in (False, True):
        rows += case_rows(by[tube]) if tube in by else missing_case_rows(tube)
    if False in by and True in by and all(math.isfinite(by[k]["discharge_time_s"]) for k in by):
        ratio = by[True]["discharge_time_s"] / by[False]["discharge_time_s"]
        seed_ratio = PAPER["discharge_time_tube_s"].value / PAPER["discharge_time_no_tube_s"].value
        rows.append(P.row("discharge time ratio tube / no tube", PAPER["tube_slows_discharge"], None,
                          headline="discharge_time_ratio", ours_text=f"{ratio:.3g}",
                          holds=ratio > 1 + 2 * DISCHARGE_TIME_SEED_SPREAD,
                          note=f"the seed's frames give {seed_ratio:.3g}"))
    return rows


def summarize(cases: list) -> Summary:
    """The summary of every case: ``numbers`` = the base cases (:func:`base_cases`), the
    level they are of and their throughput (clumps and member spheres); ``report`` = the
    rows of :func:`report_rows`."""
    level, chosen = base_cases(cases)
    cpu = float(sum(c["cpu_time_s"] for c in chosen))
    steps = float(sum(c["particle_steps"] for c in chosen))
    rate = steps / cpu if cpu > 0 else 0.0
    numbers = dict(cases=chosen, analysed_level=level, particle_steps_per_s=rate, clump_steps_per_s=rate,
                   sphere_steps_per_s=CLUMP_MEMBERS * rate,
                   particle_note=f"particles are clumps ({CLUMP_MEMBERS} spheres each); "
                                 "particle_steps_per_s counts clump-steps")
    return Summary(numbers=numbers, report=report_rows(chosen))
