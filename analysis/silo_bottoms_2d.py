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

from silolib.params.silo_bottoms_2d import BOTTOMS, LEVELS, SiloBottoms2DParams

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
    list of dict(outlet, t_start_s, t_end_s, duration_s, ongoing) with times since
    the opening; ``ongoing`` when the stop lasts until the end of the run.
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
                events.append(dict(outlet=int(j), t_start_s=float(a - t_open), t_end_s=float(b - t_open),
                                   duration_s=float(b - a), ongoing=bool(b >= t_end)))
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


def arch_grains(x, z, r, outlet_centre_m: float, outlet_width_m: float, hopper_angle_deg: float,
                tol: float = ARCH_CONTACT_TOL) -> np.ndarray:
    """The arch over one outlet: the chain of touching grains from the bottom wall left
    of the outlet to the bottom wall right of it that runs lowest.

    Parameters
    ----------
    x, z : arrays [m]   grain centres in the silo plane (outlet plane at z = 0).
    r : array [m]       grain radii.
    outlet_centre_m, outlet_width_m : float [m]   the outlet's centre x and width.
    hopper_angle_deg : float [deg]   angle of the bottom walls next to the outlet from the
        horizontal (0 = flat; the wall runs from each outlet edge up and away from it).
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
    a = math.radians(hopper_angle_deg)
    half = 0.5 * outlet_width_m
    d_left = _distance_to_ray(x, z, outlet_centre_m - half, 0.0, -math.cos(a), math.sin(a))
    d_right = _distance_to_ray(x, z, outlet_centre_m + half, 0.0, math.cos(a), math.sin(a))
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
                    hopper_angle_deg: float) -> list:
    """Adds the arch grains to each arch event (in place) from the run's arch snapshots.

    For an event over outlet j the first snapshot of that outlet taken during the stop
    is searched with :func:`arch_grains`; the event gets ``n_arch_grains`` (0 when no
    chain spans the outlet, None when the run stored no snapshot for it),
    ``arch_grain_ids`` and ``arch_top_m`` (highest grain top of the arch above the outlet
    plane [m]).  Returns, per event with a snapshot, the grains of that snapshot (x, z,
    r [m]) and the arch indices, for the figure.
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
        found = arch_grains(g[:, 2], g[:, 3], g[:, 4], outlet_centres[j], outlet_width_m, hopper_angle_deg)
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
    ``rate``: the :class:`analysis.discharge.FlowRate`; plus t_open, t_end (run times [s]),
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
    views = describe_arches(events, f, t_open, [float(c) for c in np.atleast_1d(f["outlet_centres"].data)],
                            float(a["outlet_width_m"]), float(a["hopper_angle_deg"]))
    k_last = int(a["n_snapshots"]) - 1
    n0 = len(f["initial_ids"].data)
    k_pat = int(np.argmin([abs(len(f[f"snapshot_{k}_ids"].data) / n0 - 0.5) for k in range(k_last + 1)]))
    return dict(
        t_open=t_open, t_end=t_end, window=window, p_window=p_window, k_last=k_last, rate=rate,
        static=static, dynamic=dynamic, events=events, arches=views,
        series=dict(t=t - t_open, pressure=pres, mean_bottom=pres.mean(axis=1), tt=tt, mm=mm,
                    ex_t=ex_t - t_open, ex_m=ex_m, outlet=outlet, t_end=t_end - t_open),
        geometry=dict(width=width, outlet_width=float(a["outlet_width_m"]), angle=float(a["hopper_angle_deg"]),
                      n_outlets=n_out, height=float(np.max(f["initial_positions_xz"].data[:, 1])) + 0.02),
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
    seg_out = outlet_segments(dynamic.shape[0], n_out)
    k_last = arr["k_last"]
    d_large = float(p["diameter_large_m"])
    d_thr = DEAD_ZONE_THRESHOLD_D * d_large
    dead = dead_zone_fraction(f["initial_ids"].data, f["initial_positions_xz"].data,
                              f[f"snapshot_{k_last}_ids"].data, f[f"snapshot_{k_last}_positions_xz"].data, d_thr)
    return dict(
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
    )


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


def base_cases(cases: list) -> dict:
    """One case per bottom: the run with the largest time step (the production step; the
    time-step study's smaller steps are extra runs).  bottom -> case."""
    by_bottom = {}
    for c in sorted(cases, key=lambda c: -c["timestep_s"]):
        by_bottom.setdefault(c["bottom"], c)
    return by_bottom


#: keys of an extra run (a run that is not its bottom's base case) kept in the summary
EXTRA_RUN_KEYS = ("bottom", "state_id", "timestep_s", "mean_flow_rate_kg_per_s",
                  "mean_bottom_pressure_discharge_Pa", "max_bottom_pressure_Pa")


def summarize(cases: list) -> Summary:
    """Summary numbers (``cases``: the base case of each bottom, in :data:`BOTTOM_ORDER`;
    ``extra_runs``: the others' main numbers) and the report rows."""
    if not cases:
        raise ValueError("cases: no run to summarize")
    by_bottom = base_cases(cases)
    chosen = [by_bottom[b] for b in BOTTOM_ORDER if b in by_bottom]
    extra = [{k: c[k] for k in EXTRA_RUN_KEYS} for c in cases if all(c is not b for b in chosen)]
    return Summary(numbers=dict(cases=chosen, extra_runs=extra), report=report_rows(by_bottom))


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


STUDIES = {
    "arches": Study(
        title="silo_bottoms_2d: arching of the double bottom against the outlet width (beds emptied)",
        required_keys=("runs", "by_outlet_width"), report_rows=arches_report_rows, build=build_arches),
}
