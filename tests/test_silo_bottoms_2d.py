"""Tests of silo_bottoms_2d (seed 002): parameters, geometry, analysis on synthetic
data with known answers, the scenario interface and its comparison with the seed, the
arching study, the level tables, and real smoke runs of YADE."""
import json
import math
import os
import subprocess

import numpy as np
import pytest

from analysis import io, paper, pipeline, scenario, speed_error
from analysis import silo_bottoms_2d as A
from analysis.figures import silo_bottoms_2d as F
from silolib import materials
from silolib.constants import GRAVITY
from silolib.geometry.box import (lambda_roof_bottom_profile, outlet_wall_angles_deg, profile_height,
                                  profile_wall_length, segments_at_outlets, slot_bottom_height,
                                  slot_bottom_profile, slot_silo_from_profile, slot_silo_wall_segments)
from silolib.params import params_for_level
from silolib.params.silo_bottoms_2d import LEVELS, SiloBottoms2DParams, damped_single_contact_limit_s
from silolib.tables import read_table

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ---- parameters ----------------------------------------------------------------------------

def test_defaults_are_the_seed():
    p = SiloBottoms2DParams()
    assert (p.n_small, p.n_large) == (3500, 4000)
    assert (p.diameter_small_m, p.diameter_large_m) == (0.006, 0.0075)
    assert p.density_kg_m3 == 1033.0
    assert (p.kn_grain_N_m, p.kn_wall_N_m) == (2.8322e4, 5.6645e4)
    # critical step sqrt(m_min / kn_wall) of a 6 mm sphere
    m = 1033 * math.pi / 6 * 0.006 ** 3
    assert p.critical_timestep_s() == pytest.approx(math.sqrt(m / 5.6645e4), rel=1e-12)
    assert p.timestep() == pytest.approx(0.25 * p.critical_timestep_s())


def test_seed_damping_is_overdamped_and_capped():
    p = SiloBottoms2DParams()
    d = p.contact_damping()
    m = 1033 * math.pi / 6 * 0.006 ** 3
    assert materials.restitution_from_damping(130.48, 2.8322e4, m / 2) == 0.0
    assert d["zeta_seed_grain"] > 40
    assert d["cn_grain"] == pytest.approx(2 * math.sqrt(m / 2 * 2.8322e4))
    # the cap keeps the rigid-wall rule cn_wall = 2 cn_grain (to the seed's kn rounding)
    assert d["cn_wall"] == pytest.approx(2 * d["cn_grain"], rel=1e-4)


@pytest.mark.parametrize("bad,match", [
    (dict(bottom="conical"), r"^bottom: must be one of"),
    (dict(n_small=-1), r"^n_small: must be >= 0"),
    (dict(diameter_small_m=-0.006), r"^diameter_small_m: must be > 0"),
    (dict(diameter_large_m=float("nan")), r"^diameter_large_m: must be finite"),
    (dict(density_kg_m3=0.0), r"^density_kg_m3: must be > 0"),
    (dict(outlet_width_single_m=0.4), r"^outlet_width_single_m: outlet 0.4 m must be smaller"),
    (dict(bottom="double", outlet_width_double_m=0.2), r"^outlet_width_double_m: outlet 0.2 m must be smaller"),
    (dict(n_small=0, n_large=0), r"^n_small: n_small \+ n_large must be >= 1"),
    (dict(n_large=40000), r"^n_large: 43500 grains need about"),                     # more grains than fit
    (dict(diameter_large_m=0.09, n_large=10), r"^diameter_large_m: largest grain 0.09 m does not pass"),
    (dict(kn_wall_N_m=1e5), r"^kn_wall_N_m: must not exceed 2 × kn_grain_N_m"),     # no wall material in series
    (dict(timestep_s=1e-3), r"^timestep_s: 0.001 s is not below the critical step"),
    (dict(friction_grain=-0.1), r"^friction_grain: must be >= 0"),
])
def test_bad_input_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        SiloBottoms2DParams(**bad)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="n_large"):
        SiloBottoms2DParams(n_large=40000)
    with pytest.raises(ValueError, match="outlet_width_double_m"):
        SiloBottoms2DParams(bottom="double", outlet_width_double_m=0.25)
    with pytest.raises(ValueError, match="bottom"):
        SiloBottoms2DParams.from_table_row({"botom": "flat"})


def test_levels_and_tables():
    for level in ("smoke", "quick", "full"):
        p = params_for_level("silo_bottoms_2d", level)
        assert A.check_mass_fractions(LEVELS[level]["run"]["mass_fractions"])
        assert p.scenario == "silo_bottoms_2d"
        header, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", f"silo_bottoms_2d.{level}.table"))
        assert "description" in header and "level" in header
        assert sorted(r["bottom"] for r in rows) == ["double", "flat", "hopper"]
        for r in rows:
            assert r["level"] == level
            params_for_level("silo_bottoms_2d", level, {k: v for k, v in r.items()
                                                          if k not in ("description", "level")})
        assert LEVELS[level]["run"]["record_period_s"] <= 0.1   # >= 10 Hz
    assert params_for_level("silo_bottoms_2d", "full").n_grains == 7500
    # the reference level: the seed's bed, two seeds of the double, every row valid
    header, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", "silo_bottoms_2d.reference.table"))
    assert "description" in header and all(r["level"] == "reference" for r in rows)
    ps = [params_for_level("silo_bottoms_2d", "reference", {k: v for k, v in r.items()
                                                            if k not in ("description", "level")}) for r in rows]
    assert all(p.n_grains == 7500 and not p.damping_switch for p in ps)
    assert sorted((p.bottom, p.seed) for p in ps) == [("double", 1), ("double", 2), ("flat", 1), ("hopper", 1)]
    assert LEVELS["reference"]["run"]["discharge_time_s"] >= 4.7     # past the seed's first arch
    # the study tables: every row valid at its level, no two rows alike
    for study in ("damping", "equal_mass", "double_readings"):
        ids = pipeline.study_state_ids("silo_bottoms_2d", study)
        assert len(ids) == len(set(ids)), study
    # the double-readings study shares the equal-mass study's runs (the same folder reuses them)
    assert set(pipeline.study_state_ids("silo_bottoms_2d", "equal_mass")) <= \
        set(pipeline.study_state_ids("silo_bottoms_2d", "double_readings"))
    _, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", "silo_bottoms_2d.damping.table"))
    caps = sorted({float(r["max_damping_ratio"]) for r in rows})
    assert caps == [1.0, 10.0, 51.0] and all(r["level"] == "quick" for r in rows)
    assert LEVELS["quick"]["run"]["discharge_time_s"] >= 0.3


# ---- geometry ---------------------------------------------------------------------------

@pytest.mark.parametrize("bottom", ["flat", "hopper", "double"])
def test_segments_cover_the_bottom(bottom):
    p = SiloBottoms2DParams(bottom=bottom)
    depth = 0.02
    mesh, L = slot_silo_wall_segments(p.silo_width_m, depth, p.silo_height_m, p.outlet_width_m,
                                      p.hopper_angle_deg, p.n_outlets, 10)
    # equal lengths, summing to the bottom wall length (width minus outlets, over cos α)
    wall_len = (p.silo_width_m - p.n_outlets * p.outlet_width_m) / math.cos(math.radians(p.hopper_angle_deg))
    assert np.allclose(L, wall_len / 10)
    total = sum(mesh.area(f"bottom_segment_{k}") for k in range(10))
    assert total == pytest.approx(mesh.area("bottom"), rel=1e-12)
    assert total == pytest.approx(wall_len * depth, rel=1e-12)
    for k in range(10):
        assert mesh.area(f"bottom_segment_{k}") == pytest.approx(L[k] * depth, rel=1e-9)
    # segments numbered left to right; inward normals point up
    xs = [mesh.centroids()[mesh.groups[f"bottom_segment_{k}"]][:, 0].mean() for k in range(10)]
    assert np.all(np.diff(xs) > 0)
    assert np.all(mesh.normals()[mesh.groups["bottom"]][:, 2] > 0)


@pytest.mark.parametrize("bottom,centres", [("flat", [0.2]), ("hopper", [0.2]), ("double", [0.1, 0.3])])
def test_outlet_positions(bottom, centres):
    p = SiloBottoms2DParams(bottom=bottom)
    assert p.outlet_centres_m() == pytest.approx(centres)
    mesh, _ = slot_silo_wall_segments(p.silo_width_m, 0.02, p.silo_height_m, p.outlet_width_m,
                                      p.hopper_angle_deg, p.n_outlets, 10)
    for j, xc in enumerate(centres):
        lid = mesh.triangles()[mesh.groups[f"outlet_lid_{j}"]]
        assert lid[..., 0].min() == pytest.approx(xc - 0.5 * p.outlet_width_m)
        assert lid[..., 0].max() == pytest.approx(xc + 0.5 * p.outlet_width_m)
        assert np.allclose(lid[..., 2], 0.0)
        assert slot_bottom_height(np.array([xc]), p.silo_width_m, p.outlet_width_m,
                                  p.hopper_angle_deg, p.n_outlets)[0] == 0.0
    # hopper heights: 0.16 m (hopper), the double's ridge 0.08 m at the middle
    if bottom == "hopper":
        assert p.hopper_height_m == pytest.approx(0.16)
    if bottom == "double":
        assert slot_bottom_height(np.array([0.2]), 0.4, 0.04, 45.0, 2)[0] == pytest.approx(0.08)


# ---- analysis on synthetic data ---------------------------------------------------------------

def test_segment_pressure_known_value():
    f = np.array([[1.0, 2.0], [3.0, 0.0]])
    p = A.segment_pressure(f, np.array([0.04, 0.02]), 0.0075)
    assert p[0, 0] == pytest.approx(1.0 / (0.04 * 0.0075))
    assert p[0, 1] == pytest.approx(2.0 / (0.02 * 0.0075))
    with pytest.raises(ValueError, match="normal_force: contains NaN"):
        A.segment_pressure([np.nan, 1.0], [0.04, 0.04], 0.0075)
    with pytest.raises(ValueError, match="segment_length, thickness: must be > 0"):
        A.segment_pressure([1.0, 1.0], [0.04, 0.0], 0.0075)


def test_hydrostatic_column_pressure():
    # a column of weight W resting on a flat bottom of 10 equal segments: p = W / (w t)
    W, w, t = 12.0, 0.32, 0.0075
    f = np.full((5, 10), W / 10)
    p = A.segment_pressure(f, np.full(10, w / 10), t)
    assert np.allclose(p.mean(axis=1), W / (w * t))


def _alternating_exits():
    """Outlet 0 flows 0-2 s and 5-10 s, outlet 1 flows 0-4 s and 8-10 s (10 grains/s)."""
    t0 = np.r_[np.arange(0.05, 2.0, 0.1), np.arange(5.05, 10.0, 0.1)]
    t1 = np.r_[np.arange(0.05, 4.0, 0.1), np.arange(8.05, 10.0, 0.1)]
    times = np.r_[t0, t1]
    outlet = np.r_[np.zeros(len(t0), int), np.ones(len(t1), int)]
    return times, outlet


def test_arch_detection_known_events():
    times, outlet = _alternating_exits()
    st = np.arange(0.0, 10.01, 0.1)
    over = np.full((len(st), 2), 20.0)
    ev = A.arch_events(times, outlet, 0.0, 10.0, 1.0, st, over)
    assert [(e["outlet"], round(e["t_start_s"], 2), round(e["t_end_s"], 2)) for e in ev] == \
        [(0, 1.95, 5.05), (1, 3.95, 8.05)]
    assert A.alternations(ev) == 1
    # two outlets clogging for good one after the other: no switch
    assert A.alternations([dict(outlet=1, t_start_s=0.3, ongoing=True), dict(outlet=0, t_start_s=0.5, ongoing=True)]) == 0
    assert A.alternations([dict(outlet=1, t_start_s=0.3, ongoing=False), dict(outlet=0, t_start_s=0.5, ongoing=True)]) == 1
    # a shorter window does not see more (10 grains/s), a longer one misses both
    assert len(A.arch_events(times, outlet, 0.0, 10.0, 0.5, st, over)) == 2
    assert A.arch_events(times, outlet, 0.0, 10.0, 5.0, st, over) == []
    # no grains over the outlet: the outlet ran empty, not an arch
    assert A.arch_events(times, outlet, 0.0, 10.0, 1.0, st, np.zeros_like(over)) == []


def test_arch_ongoing_at_the_end():
    t = np.arange(0.05, 3.0, 0.1)
    st = np.linspace(0, 6, 61)
    ev = A.arch_events(t, np.zeros(len(t), int), 0.0, 6.0, 1.0, st, np.full((61, 1), 10.0))
    assert len(ev) == 1 and ev[0]["ongoing"] and ev[0]["duration_s"] == pytest.approx(6.0 - 2.95)


def _chain(x0, z0, radius, angles_deg):
    """Centres of touching discs of one radius, each 2 r from the last along the given angles."""
    pts = [(x0, z0)]
    for a in np.radians(angles_deg):
        pts.append((pts[-1][0] + 2 * radius * math.cos(a), pts[-1][1] + 2 * radius * math.sin(a)))
    return np.array(pts)


def test_arch_grains_finds_a_known_arch_under_a_load():
    r, w = 0.006, 0.04
    arch = _chain(-0.5 * w - 0.5 * r, r, r, [60, 30, 0, -30, -60])     # both ends rest on the floor
    assert arch[0, 0] < -0.5 * w and arch[-1, 0] > 0.5 * w
    # a second, higher chain resting on the arch, plus loose grains far from the outlet
    load = arch[1:-1] + np.array([0.0, 2.2 * r])
    loose = np.array([[0.0, 0.2], [0.05, 0.1]])
    pts = np.vstack([load, arch, loose])
    rad = np.full(len(pts), r)
    found = A.arch_grains(pts[:, 0], pts[:, 1], rad, 0.0, w, 0.0)
    assert list(found) == list(range(len(load), len(load) + len(arch)))
    # the same in shuffled order
    perm = np.random.default_rng(3).permutation(len(pts))
    found = A.arch_grains(pts[perm, 0], pts[perm, 1], rad[perm], 0.0, w, 0.0)
    assert sorted(perm[found]) == list(range(len(load), len(load) + len(arch)))


def test_arch_grains_is_empty_without_a_spanning_chain():
    r, w = 0.006, 0.04
    arch = _chain(-0.5 * w - 0.5 * r, r, r, [60, 30, 0, -30, -60])
    broken = np.delete(arch, 3, axis=0)
    assert A.arch_grains(broken[:, 0], broken[:, 1], np.full(len(broken), r), 0.0, w, 0.0).size == 0
    # a chain too short to reach the right edge is no arch either
    short = arch[:4]
    assert A.arch_grains(short[:, 0], short[:, 1], np.full(4, r), 0.0, w, 0.0).size == 0
    assert A.arch_grains([], [], [], 0.0, w, 0.0).size == 0


def test_arch_grains_on_inclined_walls():
    r, w, angle = 0.004, 0.04, 45.0
    a = math.radians(angle)
    s = 0.01    # arc length up the left wall from the outlet edge to the contact point
    start = (-0.5 * w - s * math.cos(a) + r * math.sin(a), s * math.sin(a) + r * math.cos(a))
    # a flat-topped symmetric chain: equal steps rising, flat, falling
    angles = [40, 20, 0, 0, 0, 0, -20, -40]
    pts = _chain(start[0], start[1], r, angles)
    pts[:, 0] -= 0.5 * (pts[0, 0] + pts[-1, 0])          # centre it on the outlet
    dist_right = A._distance_to_ray(pts[-1, 0], pts[-1, 1], 0.5 * w, 0.0, math.cos(a), math.sin(a))
    dist_left = A._distance_to_ray(pts[0, 0], pts[0, 1], -0.5 * w, 0.0, -math.cos(a), math.sin(a))
    # move the chain down until both ends touch the walls
    pts[:, 1] -= min(dist_left, dist_right) - r
    found = A.arch_grains(pts[:, 0], pts[:, 1], np.full(len(pts), r), 0.0, w, angle)
    assert list(found) == list(range(len(pts)))
    # lifted off the walls it is no arch
    lifted = pts + np.array([0.0, 0.01])
    assert A.arch_grains(lifted[:, 0], lifted[:, 1], np.full(len(pts), r), 0.0, w, angle).size == 0


def _chain_on_walls(radius, w, angle_deg, angles):
    """A symmetric chain of touching discs centred on the outlet, moved vertically until its
    end discs touch the two inclined walls (signed distance to the left wall line = r)."""
    a = math.radians(angle_deg)
    pts = _chain(0.0, 0.0, radius, angles)
    pts[:, 0] -= 0.5 * (pts[0, 0] + pts[-1, 0])
    normal = (math.sin(a), math.cos(a))            # the left wall's normal into the silo
    signed = (pts[0, 0] + 0.5 * w) * normal[0] + pts[0, 1] * normal[1]
    pts[:, 1] += (radius - signed) / normal[1]
    return pts


def test_arch_grains_picks_the_lowest_of_two_spanning_chains():
    r, w, angle = 0.004, 0.04, 45.0
    low = _chain_on_walls(r, w, angle, [40, 20, 0, 0, 0, 0, -20, -40])
    high = _chain_on_walls(r, w, angle, [40, 20] + [0] * 10 + [-20, -40])
    gap = np.min(np.hypot(low[:, None, 0] - high[None, :, 0], low[:, None, 1] - high[None, :, 1]))
    assert gap > 2.2 * r              # two separate chains, both anchored on the walls
    pts = np.vstack([high, low])
    rad = np.full(len(pts), r)
    found = A.arch_grains(pts[:, 0], pts[:, 1], rad, 0.0, w, angle)
    assert list(found) == list(range(len(high), len(pts)))
    # without the low chain the high one is the arch
    found = A.arch_grains(high[:, 0], high[:, 1], np.full(len(high), r), 0.0, w, angle)
    assert list(found) == list(range(len(high)))


def test_arch_grains_refuses_bad_input():
    with pytest.raises(ValueError, match="r: radii"):
        A.arch_grains([0.0], [0.0], [-1.0], 0.0, 0.04, 0.0)
    with pytest.raises(ValueError, match="x"):
        A.arch_grains([float("nan")], [0.0], [1.0], 0.0, 0.04, 0.0)
    with pytest.raises(ValueError, match="outlet_width_m"):
        A.arch_grains([0.0], [0.0], [1.0], 0.0, 0.0, 0.0)


def test_grains_before_first_arch():
    t = np.array([0.1, 0.2, 0.3, 2.5, 0.15])
    outlet = np.array([0, 0, 1, 0, 1])
    events = [dict(outlet=0, t_start_s=0.2), dict(outlet=0, t_start_s=3.0)]
    assert A.grains_before_first_arch(t, outlet, events, 0.0, 2) == [2, None]
    assert A.grains_before_first_arch(t + 1.0, outlet, events, 1.0, 2) == [2, None]


def test_flowing_timeline():
    times, outlet = _alternating_exits()
    t, fl = A.flowing_timeline(times, outlet, 2, 0.0, 10.0, 0.5, 0.1)
    at = lambda s: int(round(s / 0.1))  # noqa: E731
    assert fl[at(1.0), 0] == 1 and fl[at(3.0), 0] == 0 and fl[at(3.0), 1] == 1
    assert fl[at(6.0), 1] == 0 and fl[at(9.0), 1] == 1


def test_outlet_index():
    assert list(A.outlet_index([0.05, 0.19, 0.21, 0.39], 0.4, 2)) == [0, 0, 1, 1]
    assert list(A.outlet_index([0.05, 0.39], 0.4, 1)) == [0, 0]


def test_dead_zone_fraction():
    ids0 = np.arange(10)
    p0 = np.zeros((10, 2))
    # grains 0-5 left; 6, 7 moved 1 cm; 8, 9 moved 1 mm
    ids1 = np.array([6, 7, 8, 9])
    p1 = np.array([[0.01, 0], [0, -0.01], [0.001, 0], [0, 0.001]])
    assert A.dead_zone_fraction(ids0, p0, ids1, p1, 0.0075) == pytest.approx(0.2)


def test_mean_flow_rate_constant_flow():
    t = np.linspace(0, 10, 1001)
    m = 0.3 * t
    r = A.mean_flow_rate(t, m, bed_mass=3.0)        # emptied: 10-80 % window
    assert r.rate_kg_per_s == pytest.approx(0.3, rel=1e-9)
    r = A.mean_flow_rate(t, m, bed_mass=5.0)        # 60 % left: 10-60 % window
    assert r.rate_kg_per_s == pytest.approx(0.3, rel=1e-9)


def test_outlet_segments_match_the_geometry():
    assert A.outlet_segments(10, 1) == [4, 5]
    assert A.outlet_segments(10, 2) == [2, 7]
    # the geometry agrees: those segments are the ones with a facet at an outlet edge
    for bottom, n_out in (("flat", 1), ("double", 2)):
        p = SiloBottoms2DParams(bottom=bottom)
        mesh, _ = slot_silo_wall_segments(p.silo_width_m, 0.02, p.silo_height_m, p.outlet_width_m,
                                          p.hopper_angle_deg, n_out, 10)
        edges = [xc + s * 0.5 * p.outlet_width_m for xc in p.outlet_centres_m() for s in (-1, 1)]
        touching = sorted(k for k in range(10)
                          if any(np.isclose(mesh.triangles()[mesh.groups[f"bottom_segment_{k}"]][..., 0], e).any()
                                 for e in edges))
        assert touching == A.outlet_segments(10, n_out)


# ---- the scenario interface and the comparison with the seed -------------------------------------

def test_module_implements_the_interface():
    scenario.check_module(A, "silo_bottoms_2d")
    for name, entry in A.PAPER.items():
        assert entry.source.startswith("seed 002, "), name
    # every ordering claim states its resolution in its criterion
    for name in ("flat_fastest", "static_pressure_flat_highest", "static_pressure_double_lowest",
                 "mean_pressure_flat_highest", "mean_pressure_double_lowest",
                 "max_pressure_flat_highest", "max_pressure_double_lowest"):
        assert "is 'equal'" in A.PAPER[name].criterion and "%" in A.PAPER[name].criterion, name
    # the headlines the speed-against-error sweep compares (docs/speed_error/silo_bottoms_2d.json)
    with open(os.path.join(REPO, "docs", "speed_error", "silo_bottoms_2d.json")) as f:
        stored = json.load(f)
    assert [[h.key, h.label, h.unit] for h in A.HEADLINES] == stored["headlines"]
    assert {h.key: h.why_not_in_max for h in A.HEADLINES if not h.in_max} == stored["not_in_max"]
    # the conclusions of the speed-against-error studies reach the report as data, each with its source
    findings = speed_error.check_findings(stored, "docs/speed_error/silo_bottoms_2d.json")
    assert len(findings) >= 3 and all(f["source"].startswith(("docs/silo_bottoms_2d.md", "benchmarks/"))
                                      for f in findings)
    assert set(A.STUDIES) == {"arches", "damping", "equal_mass", "double_readings"}
    for name in A.STUDIES:
        assert os.path.exists(os.path.join(REPO, "yade_scripts", "tables", f"silo_bottoms_2d.{name}.table")), name


def test_extreme_and_resolution():
    v = {"flat": 100.0, "hopper": 90.0, "double": 80.0}
    assert A.extreme(v, "highest") == ("flat", pytest.approx(10 / 90))
    assert A.extreme(v, "lowest") == ("double", pytest.approx(10 / 90))
    assert A.is_extreme(v, "flat", "highest", 0.07) and A.is_extreme(v, "double", "lowest", 0.07)
    # 11 % apart: "equal" at a 15 % resolution
    assert not A.is_extreme(v, "flat", "highest", 0.15)
    assert (A.FLOW_RATE_RESOLUTION_REL, A.STATIC_PRESSURE_RESOLUTION_REL, A.PRESSURE_RESOLUTION_REL,
            A.MAX_SEGMENT_RESOLUTION_REL, A.DEAD_ZONE_RESOLUTION) == (0.05, 0.11, 0.07, 0.25, 0.02)
    # inside the resolution: equal, so the claim does not hold
    close = {"flat": 100.0, "hopper": 99.0, "double": 80.0}
    assert not A.is_extreme(close, "flat", "highest", 0.07)
    assert not A.is_extreme({"flat": 80.0, "hopper": 90.0, "double": 100.0}, "flat", "highest", 0.07)
    with pytest.raises(ValueError, match="which: 'highest' or 'lowest'"):
        A.extreme(v, "largest")
    with pytest.raises(ValueError, match="values: need at least two"):
        A.extreme({"flat": 1.0}, "highest")


def _case(bottom, **kw):
    """A synthetic case with the keys summarize reads."""
    c = dict(bottom=bottom, state_id=f"{bottom}{kw.pop('tag', '')}", timestep_s=1.1e-5, timestep_fraction=0.25,
             mean_flow_rate_kg_per_s=0.2, mean_flow_rate_se_kg_per_s=1e-4, mean_bottom_pressure_static_Pa=1000.0,
             mean_bottom_pressure_discharge_Pa=1000.0, max_bottom_pressure_Pa=1500.0, pressure_window_s=0.5,
             outlet_segment_pressure_ratio=1.5, arch_events=[], n_arch_events=0, arch_alternations=0,
             discharge_time_s=1.0, discharged_fraction=0.4, discharge_end="duration", dead_zone_fraction=0.0,
             dead_zone_threshold_m=0.0075)
    c.update(kw)
    return c


def _seed_like_cases():
    """The seed's orderings, each by a margin beyond its resolution."""
    return [_case("flat", mean_flow_rate_kg_per_s=0.30, mean_bottom_pressure_static_Pa=1400.0,
                  mean_bottom_pressure_discharge_Pa=1400.0, max_bottom_pressure_Pa=2200.0, dead_zone_fraction=0.07),
            _case("hopper", mean_flow_rate_kg_per_s=0.25, mean_bottom_pressure_static_Pa=1200.0,
                  mean_bottom_pressure_discharge_Pa=1200.0, max_bottom_pressure_Pa=1600.0),
            _case("double", mean_flow_rate_kg_per_s=0.15, mean_bottom_pressure_static_Pa=1000.0,
                  mean_bottom_pressure_discharge_Pa=1000.0, max_bottom_pressure_Pa=1100.0)]


def _verdicts(rows):
    return {r["headline"]: r["verdict"] for r in rows}


def test_summarize_picks_the_production_step_and_judges_the_seed_claims():
    cases = _seed_like_cases()
    small_step = _case("flat", tag="_seedstep", timestep_s=5.27e-6, mean_flow_rate_kg_per_s=0.01)
    s = A.summarize(cases[:1] + [small_step] + cases[1:])
    assert [c["bottom"] for c in s.numbers["cases"]] == ["flat", "hopper", "double"]
    assert s.numbers["cases"][0]["state_id"] == "flat"                    # the largest step is the base case
    assert s.numbers["extra_runs"] == [{k: small_step[k] for k in A.EXTRA_RUN_KEYS}]
    assert set(s.numbers) == {"cases", "extra_runs", "arch_runs"}
    paper.check_rows(s.report, "test")
    v = _verdicts(s.report)
    for key in ("flow_rate_highest", "pressure_static_highest", "pressure_static_lowest",
                "pressure_discharge_highest", "pressure_discharge_lowest", "max_segment_pressure_highest",
                "max_segment_pressure_lowest", "outlet_segment_pressure", "dead_zone_flat"):
        assert v[key] == paper.REPRODUCED, key
    assert v["timestep"] == paper.NO_PAPER_VALUE
    # a 1 s discharge that neither emptied nor arched ends before the seed's first arch (4.7 s)
    assert v["arch_alternation"] == paper.NOT_RESOLVED
    assert len({r["headline"] for r in s.report}) == len(s.report)        # stable, unique row keys


def test_summarize_verdicts_follow_the_resolution():
    cases = _seed_like_cases()
    cases[0].update(mean_flow_rate_kg_per_s=0.26)             # 4 % above the hopper: "equal" at 5 %
    cases[0].update(mean_bottom_pressure_static_Pa=1300.0)    # 8.3 % above the hopper: "equal" at 11 %
    cases[0].update(mean_bottom_pressure_discharge_Pa=1300.0)  # the same 8.3 % is beyond 7 % in the discharge window
    cases[0].update(max_bottom_pressure_Pa=1900.0)            # 19 % above the hopper: "equal" at 25 %
    cases[2].update(outlet_segment_pressure_ratio=1.2)        # inside 25 % of 1
    cases[1].update(dead_zone_fraction=0.055)                 # 0.015 below the flat's: inside 0.02
    v = _verdicts(A.summarize(cases).report)
    for key in ("flow_rate_highest", "pressure_static_highest", "max_segment_pressure_highest",
                "outlet_segment_pressure", "dead_zone_flat"):
        assert v[key] == paper.NOT_REPRODUCED, key
    for key in ("pressure_static_lowest", "pressure_discharge_highest", "max_segment_pressure_lowest"):
        assert v[key] == paper.REPRODUCED, key


def test_arch_alternation_is_judged_once_the_run_can_show_it():
    cases = _seed_like_cases()
    ev = [dict(outlet=1, t_start_s=4.7, t_end_s=13.0, duration_s=8.3, ongoing=False),
          dict(outlet=0, t_start_s=18.0, t_end_s=20.0, duration_s=2.0, ongoing=True)]
    cases[2].update(discharge_time_s=20.0, arch_events=ev, n_arch_events=2, arch_alternations=A.alternations(ev))
    assert _verdicts(A.summarize(cases).report)["arch_alternation"] == paper.REPRODUCED
    # emptied without an arch: resolved, and not reproduced
    cases[2].update(discharge_time_s=3.0, discharge_end="empty", arch_events=[], n_arch_events=0,
                    arch_alternations=0)
    assert _verdicts(A.summarize(cases).report)["arch_alternation"] == paper.NOT_REPRODUCED


def test_missing_bottoms_are_not_reproduced():
    rows = A.summarize([_case("double")]).report
    assert rows and all(r["verdict"] == paper.NOT_REPRODUCED for r in rows)
    assert all("no run of the flat, hopper bottom(s)" in r["ours"] for r in rows)
    with pytest.raises(ValueError, match="cases: no run"):
        A.summarize([])


def _study(alternations_at_seed_width):
    def width(w, alt):
        return dict(outlet_width_m=w, outlet_over_d_large=w / 0.0075, n_runs=3, runs_with_arches=3,
                    runs_with_alternation=alt, runs_with_broken_arch=1, runs_jammed=3, mean_discharged_fraction=0.5)
    return dict(runs=[dict(n_grains=2500)], source="test",
                by_outlet_width=[width(0.04, alternations_at_seed_width), width(0.03, 1)])


def test_arches_report_row_looks_at_the_seed_width_only():
    (row,) = A.arches_report_rows(_study(0))
    assert row["verdict"] == paper.NOT_REPRODUCED and row["headline"] == "arch_study_alternation"
    assert "D = 30 mm (D/d = 4.00): 3/3 runs arched, 1 alternated" in row["ours"]
    (row,) = A.arches_report_rows(_study(1))
    assert row["verdict"] == paper.REPRODUCED


def test_stored_arches_study_is_found_and_reported(tmp_path):
    study = A.STUDIES["arches"]
    data = pipeline.load_study(str(tmp_path), "silo_bottoms_2d", "arches", study)
    assert data["source"].startswith("docs/studies/silo_bottoms_2d_arches.json (measured ")
    assert len(data["runs"]) == 9 and [w["outlet_width_m"] for w in data["by_outlet_width"]] == [0.04, 0.035, 0.03]
    (row,) = study.report_rows(data)
    # the measured study: no arch at the seed's 0.04 m in 3 seeds, so no alternation there
    assert row["verdict"] == paper.NOT_REPRODUCED and "D = 40 mm (D/d = 5.33): 0/3 runs arched" in row["ours"]


# ---- the seed's damping: over-damped contacts and their time step -----------------------------

M_SMALL = 1033 * math.pi / 6 * 0.006 ** 3       # a 6 mm sphere [kg]


def test_damping_above_critical_up_to_the_seed_literal_value():
    # a cap above the seed's zeta gives its literal dashpots; zeta computed here from Table 2
    p = SiloBottoms2DParams(max_damping_ratio=51)
    d = p.contact_damping()
    assert (d["cn_grain"], d["cn_wall"]) == (130.48, 139.62)
    assert d["zeta_grain"] == pytest.approx(130.48 / (2 * math.sqrt(M_SMALL / 2 * 2.8322e4)), rel=1e-12)
    assert d["zeta_wall"] == pytest.approx(139.62 / (2 * math.sqrt(M_SMALL * 5.6645e4)), rel=1e-12)
    assert 50 < d["zeta_grain"] < 51 and 27 < d["zeta_wall"] < 28
    d10 = SiloBottoms2DParams(max_damping_ratio=10).contact_damping()
    assert d10["cn_grain"] == pytest.approx(10 * 2 * math.sqrt(M_SMALL / 2 * 2.8322e4), rel=1e-12)
    # the settling keeps critical damping, the discharge gets the cap (a switch)
    assert p.settle_damping_cap == 1.0 and p.damping_switch
    assert not SiloBottoms2DParams().damping_switch
    assert not SiloBottoms2DParams(max_damping_ratio=0.5).damping_switch    # settles at 0.5, as before


def test_damped_single_contact_limit_known_values():
    m, k = 2e-4, 3e4
    w0 = math.sqrt(k / m)
    assert damped_single_contact_limit_s(m, k, 0.0) == pytest.approx(2 / w0, rel=1e-12)
    c1 = 2 * math.sqrt(m * k)                                # zeta = 1
    assert damped_single_contact_limit_s(m, k, c1) == pytest.approx(2 / w0 * (math.sqrt(2) - 1), rel=1e-12)
    # over-damped: -> 2 m / c (the dashpot alone: explicit Euler on m dv/dt = -c v)
    c = 100 * c1
    assert damped_single_contact_limit_s(m, k, c) == pytest.approx(2 * m / c, rel=1e-4)
    with pytest.raises(ValueError, match="m_eff, kn, cn"):
        damped_single_contact_limit_s(m, k, -1.0)


def test_damped_critical_step_and_discharge_step():
    p = SiloBottoms2DParams()
    # no damping: the undamped critical step sqrt(m/kn_wall)
    assert SiloBottoms2DParams(cn_grain_N_s_m=0.0, cn_wall_N_s_m=0.0).damped_critical_timestep_s() == \
        pytest.approx(p.critical_timestep_s(), rel=1e-12)
    # critical damping: (sqrt(2) - 1) of it (the two pair types agree to the seed's kn rounding)
    assert p.damped_critical_timestep_s() == pytest.approx((math.sqrt(2) - 1) * p.critical_timestep_s(), rel=1e-4)
    # the default quick step stays below it: unchanged physics, unchanged state_id
    assert p.timestep() == p.discharge_timestep() < p.damped_critical_timestep_s()
    for z in (10.0, 51.0):
        q = SiloBottoms2DParams(max_damping_ratio=z)
        zeta = q.contact_damping()["zeta_grain"]
        crit = math.sqrt(M_SMALL / 2 / 2.8322e4) * (math.sqrt(1 + zeta ** 2) - zeta)
        assert q.damped_critical_timestep_s() == pytest.approx(crit, rel=1e-9)
        assert q.discharge_timestep() == pytest.approx(0.5 * crit, rel=1e-9)
        assert q.timestep() == p.timestep()                    # the bed settles at the production step
    # the literal dashpot: about 2 m_eff / c, six times below the seed's own step 5.2711e-6 s
    q = SiloBottoms2DParams(max_damping_ratio=51)
    assert 2 * q.damped_critical_timestep_s() == pytest.approx(2 * (M_SMALL / 2) / 130.48, rel=1e-3)
    assert 2 * q.damped_critical_timestep_s() < A.SEED_TIMESTEP_S / 5


def test_new_parameters_keep_the_stored_state_ids():
    # the arching study's stored runs were made before these parameters existed: their
    # table rows must still have the stored ids
    with open(os.path.join(REPO, "docs", "studies", "silo_bottoms_2d_arches.json")) as f:
        stored = {r["state_id"] for r in json.load(f)["runs"]}
    assert set(pipeline.study_state_ids("silo_bottoms_2d", "arches")) == stored
    # a value other than the legacy one is new physics
    base = SiloBottoms2DParams()
    for kw in (dict(settle_damping_ratio=0.5), dict(max_damping_ratio=10),
               dict(bottom="double", double_shape="lambda_roof")):
        assert SiloBottoms2DParams(**kw).state_id != base.state_id


@pytest.mark.parametrize("bad,match", [
    (dict(max_damping_ratio=0.0), r"^max_damping_ratio: must be > 0"),
    (dict(max_damping_ratio=-2.0), r"^max_damping_ratio: must be > 0"),
    (dict(settle_damping_ratio=0.0), r"^settle_damping_ratio: must be > 0"),
    (dict(discharge_timestep_fraction=0.0), r"^discharge_timestep_fraction: must be > 0"),
    # settling at zeta 10 with the production step: above the damped critical step
    (dict(max_damping_ratio=10, settle_damping_ratio=10), r"^timestep_fraction: the time step 1.135e-05 s is not "
                                                           r"below the damped critical step 2.265e-06 s"),
    # below the undamped critical step 4.54e-5 s but above the damped one 1.88e-5 s (zeta 1)
    (dict(timestep_s=2.0e-5), r"^timestep_s: the time step 2e-05 s is not below the damped critical step"),
    (dict(max_damping_ratio=10, discharge_timestep_fraction=1.0), r"^discharge_timestep_fraction: 1.0 puts the step"),
    (dict(bottom="double", double_shape="lambda_roof", roof_base_width_m=0.2),
     r"^roof_base_width_m: a Λ roof 0.2 m wide closes an outlet"),
    (dict(bottom="double", double_shape="lambda_roof", roof_base_width_m=0.45),
     r"^roof_base_width_m: a Λ roof 0.45 m wide leaves the silo"),
    (dict(bottom="double", double_shape="lambda_roof", roof_angle_deg=89.9),
     r"^roof_angle_deg: the Λ roof's apex \(45.84 m at 89.9°\) leaves the silo"),
    (dict(bottom="flat", double_shape="lambda_roof"), r"^double_shape: 'lambda_roof' is a reading of the double"),
    (dict(bottom="double", double_shape="lambda_roof", hopper_angle_double_deg=30.0),
     r"^hopper_angle_double_deg: not used by the Λ roof"),
    (dict(bottom="double", roof_angle_deg=30.0), r"^roof_angle_deg: only used with double_shape='lambda_roof'"),
    (dict(bottom="double", double_shape="roof"), r"^double_shape: must be one of"),
])
def test_bad_damping_and_roof_input_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        SiloBottoms2DParams(**bad)


@pytest.mark.parametrize("bad", [(0.0, 0.2), (0.1, 1.0), (-0.1,), (float("nan"),), ("a",), 0.3])
def test_bad_mass_fractions_are_refused(bad):
    with pytest.raises(ValueError, match=r"^mass_fractions: "):
        A.check_mass_fractions(bad)
    assert A.check_mass_fractions(()) == ()
    assert A.check_mass_fractions([0.1, 0.4]) == (0.1, 0.4)


# ---- the Λ roof and bottoms of any profile ------------------------------------------------------

def test_lambda_roof_profile():
    lines, gaps, h = lambda_roof_bottom_profile(0.4, 0.04)
    assert gaps == [pytest.approx((0.08, 0.12)), pytest.approx((0.28, 0.32))]
    assert h == pytest.approx(0.08)                            # 45 deg over half the 0.16 m floor
    # the roof stands on the whole floor between the outlets: outlet edge, apex, outlet edge
    assert [tuple(np.round(q, 12)) for q in lines[1]] == [(0.12, 0.0), (0.2, 0.08), (0.28, 0.0)]
    assert all(z == 0 for line in (lines[0], lines[2]) for _, z in line)
    # a narrower, steeper roof leaves floor beside its feet
    lines, _, h = lambda_roof_bottom_profile(0.4, 0.04, roof_base_width=0.1, roof_angle_deg=60.0)
    assert h == pytest.approx(0.05 * math.tan(math.radians(60)))
    assert [tuple(np.round(q, 12)) for q in lines[1]] == [(0.12, 0.0), (0.15, 0.0), (0.2, round(h, 12)),
                                                           (0.25, 0.0), (0.28, 0.0)]
    assert profile_height(np.array([0.05, 0.1, 0.175, 0.2, 0.3, 0.39]), lines) == pytest.approx(
        [0.0, 0.0, 0.025 * math.tan(math.radians(60)), h, 0.0, 0.0])
    for kw, match in ((dict(roof_base_width=0.2), "closes an outlet"), (dict(roof_base_width=0.5), "leaves the silo"),
                      (dict(roof_angle_deg=90.0), "roof_angle_deg"), (dict(roof_base_width=-0.1), "roof_base_width")):
        with pytest.raises(ValueError, match=match):
            lambda_roof_bottom_profile(0.4, 0.04, **kw)


def _triangle_set(mesh, group):
    return sorted(tuple(np.round(t.ravel(), 12)) for t in mesh.triangles()[mesh.groups[group]])


@pytest.mark.parametrize("bottom", ["flat", "hopper", "double"])
def test_profile_silo_reproduces_the_hopper_silo(bottom):
    p = SiloBottoms2DParams(bottom=bottom)
    ref, L_ref = slot_silo_wall_segments(0.4, 0.02, 1.3, p.outlet_width_m, p.hopper_angle_deg, p.n_outlets, 10)
    lines, gaps, _ = slot_bottom_profile(0.4, p.outlet_width_m, p.hopper_angle_deg, p.n_outlets)
    new, L = slot_silo_from_profile(0.4, 0.02, 1.3, lines, gaps, 10)
    assert np.allclose(L, L_ref)
    for g in ["wall_left", "wall_right", "outlet_lid", "bottom"] + [f"bottom_segment_{k}" for k in range(10)]:
        assert _triangle_set(new, g) == _triangle_set(ref, g), g
    # the outlet segments from the profile: the analysis's rule for symmetric bottoms
    assert segments_at_outlets(lines, 10) == A.outlet_segments(10, p.n_outlets)


def test_lambda_roof_mesh():
    p = SiloBottoms2DParams(bottom="double", double_shape="lambda_roof")
    lines, gaps, h = p.bottom_profile()
    mesh, L = slot_silo_from_profile(0.4, 0.02, 1.3, lines, gaps, 10)
    wall = 0.08 + 2 * math.hypot(0.08, 0.08) + 0.08
    assert profile_wall_length(lines) == pytest.approx(wall)
    assert np.allclose(L, wall / 10)
    assert sum(mesh.area(f"bottom_segment_{k}") for k in range(10)) == pytest.approx(wall * 0.02, rel=1e-12)
    for k in range(10):
        assert mesh.area(f"bottom_segment_{k}") == pytest.approx(L[k] * 0.02, rel=1e-9)
    # every bottom face lies on the profile, away from the outlets, its normal into the silo
    tri = mesh.triangles()[mesh.groups["bottom"]]
    cen = tri.mean(axis=1)
    nrm = mesh.normals()[mesh.groups["bottom"]]
    assert np.allclose(cen[:, 2], profile_height(cen[:, 0], lines), atol=1e-12)
    for xl, xr in gaps:
        assert not np.any((tri[..., 0] > xl + 1e-12) & (tri[..., 0] < xr - 1e-12))
    probe = cen + 1e-3 * nrm
    assert np.all(probe[:, 2] > profile_height(probe[:, 0], lines))
    # the roof's faces lean away from the apex
    roof = cen[:, 2] > 1e-9
    assert np.all(np.sign(nrm[roof, 0]) == np.sign(cen[roof, 0] - 0.2)) and roof.sum() > 0
    assert np.allclose(np.abs(nrm[roof, 0]), math.sin(math.radians(45)))
    # side walls down to the floor, lids over the two outlets
    assert mesh.triangles()[mesh.groups["wall_left"]][..., 2].min() == 0.0
    for j, (xl, xr) in enumerate(gaps):
        lid = mesh.triangles()[mesh.groups[f"outlet_lid_{j}"]]
        assert lid[..., 0].min() == pytest.approx(xl) and lid[..., 0].max() == pytest.approx(xr)
    # outlet segments: those with a vertex at an outlet edge
    edges = [e for g in gaps for e in g]
    touching = sorted(k for k in range(10) if any(
        np.isclose(mesh.triangles()[mesh.groups[f"bottom_segment_{k}"]][..., 0], e).any() for e in edges))
    assert segments_at_outlets(lines, 10) == touching == [2, 7]
    # walls beside each outlet: floor outside, roof inside
    assert outlet_wall_angles_deg(lines) == [pytest.approx((0.0, 45.0)), pytest.approx((45.0, 0.0))]
    assert outlet_wall_angles_deg(slot_bottom_profile(0.4, 0.04, 45.0, 2)[0]) == [pytest.approx((45.0, 45.0))] * 2
    # the bed's room: the silo minus the roof's triangle
    assert p.silo_area_m2() == pytest.approx(0.4 * 1.3 - 0.5 * 0.16 * 0.08)
    assert p.double_bottom_reading == "lambda_roof" and p.roof_height_m == pytest.approx(h)
    assert SiloBottoms2DParams(bottom="double", hopper_angle_double_deg=0).double_bottom_reading == "flat_two_slots"
    assert SiloBottoms2DParams(bottom="double").double_bottom_reading == "w_hoppers"
    assert SiloBottoms2DParams().double_bottom_reading is None


# ---- analysis: equal mass, arch breaking, orderings with spread ------------------------------------

def test_arch_events_say_how_they_broke():
    times, outlet = _alternating_exits()
    st = np.arange(0.0, 12.01, 0.1)
    ev = A.arch_events(times, outlet, 0.0, 12.0, 1.0, st, np.full((len(st), 2), 20.0))
    got = [(e["outlet"], round(e["t_s"], 2), e["broke_by"]) for e in ev]
    # outlet 0 stops 1.95-5.05 while outlet 1 is stopped too (3.95-8.05): nothing flowed in
    # the second before it resumed; outlet 1 resumes at 8.05 with outlet 0 flowing since 5.05;
    # both stop at 9.95 to the end of the run (12 s)
    assert got == [(0, 1.95, "unforced"), (1, 3.95, "other_outlet_flow"), (0, 9.95, "standing"),
                   (1, 9.95, "standing")]


def test_flow_rate_at_mass_fractions_known_rates():
    # 0.3 kg/s for the first half of a 3 kg bed, then 0.1 kg/s (an arch slowed it)
    t = np.r_[np.linspace(0, 5, 501), 5 + np.linspace(0, 15, 1501)[1:]]
    m = np.where(t <= 5, 0.3 * t, 1.5 + 0.1 * (t - 5))
    r = A.flow_rate_at_mass_fractions(t, m, 3.0, (0.1, 0.3, 0.7, 0.9))
    assert r["0.1"] == pytest.approx(0.3, rel=1e-9) and r["0.3"] == pytest.approx(0.3, rel=1e-9)
    assert r["0.7"] == pytest.approx(0.1, rel=1e-9)
    assert r["0.9"] == pytest.approx(0.1, rel=1e-9)
    # not reached: 40 % of a bed whose run stopped at 35 %
    r = A.flow_rate_at_mass_fractions(t, m, 3.0 / 0.35, (0.4,))
    assert r == {"0.4": None}
    assert A.time_at_discharged_fraction(t, m, 3.0, 0.2) == pytest.approx(2.0, abs=0.011)
    assert math.isnan(A.time_at_discharged_fraction(t, m, 3.0, 1.5))


def test_mean_and_normalised_force_at_mass_fractions():
    tt = np.linspace(0, 10, 10001)
    mm = 0.1 * tt                                    # a 1 kg bed emptying in 10 s
    ts = np.linspace(0, 10, 501)
    mean = A.mean_at_mass_fractions(ts, ts, tt, mm, 1.0, (0.2, 0.5))
    assert mean["0.2"] == pytest.approx(2.0, abs=0.02) and mean["0.5"] == pytest.approx(5.0, abs=0.02)
    # a bottom carrying the whole remaining bed: ratio 1; half of it: 0.5
    left = A.bed_mass_left(ts, tt, mm, 1.0)
    assert left == pytest.approx(1.0 - 0.1 * ts, abs=2e-4)
    force = left * GRAVITY
    ratio = A.normalised_bottom_force(ts[:-1], force[:-1], tt, mm, 1.0)
    assert ratio == pytest.approx(1.0, rel=1e-9)
    assert A.normalised_bottom_force(ts[:-1], 0.5 * force[:-1], tt, mm, 1.0) == pytest.approx(0.5, rel=1e-9)
    assert A.mean_at_mass_fractions(ts, ts, tt, mm, 3.0, (0.4,)) == {"0.4": None}     # 1/3 of the bed only


def test_order_verdict_with_seed_spread():
    s = {"flat": [1.0, 1.1, 1.05], "hopper": [0.8, 0.9, 0.85], "double": [0.5, 0.6, 0.55]}
    assert A.order_verdict(s, "flat", "highest") == "holds"
    assert A.order_verdict(s, "double", "lowest") == "holds"
    assert A.order_verdict(s, "hopper", "highest") == "contradicted"
    s["hopper"] = [0.8, 1.02, 0.9]               # overlaps the flat's range: inside the spread
    assert A.order_verdict(s, "flat", "highest") == "equal"
    # single runs: the resolution decides (4 % apart at a 5 % resolution: equal)
    one = {"flat": [1.04], "hopper": [1.0], "double": [0.6]}
    assert A.order_verdict(one, "flat", "highest", 0.05) == "equal"
    assert A.order_verdict(one, "flat", "highest", 0.03) == "holds"
    assert A.order_verdict({"flat": [None], "hopper": [1.0]}, "flat", "highest") == "no data"
    assert A.combine_verdicts(["holds", "equal"]) == "equal"
    assert A.combine_verdicts(["holds", "no data", "holds"]) == "holds"
    assert A.combine_verdicts(["holds", "contradicted"]) == "contradicted"
    with pytest.raises(ValueError, match="which"):
        A.order_verdict(s, "flat", "largest")


def test_poisson_upper_rate_known_limits():
    # the classical 95 % upper limits of a Poisson mean: 2.996 (0 events), 4.744 (1), 6.296 (2)
    assert A.poisson_upper_rate(0, 1000) == pytest.approx(-math.log(0.05) / 1000, rel=1e-9)
    assert A.poisson_upper_rate(1, 1.0) == pytest.approx(4.7439, rel=1e-4)
    assert A.poisson_upper_rate(2, 1.0) == pytest.approx(6.2958, rel=1e-4)
    with pytest.raises(ValueError, match="n: need > 0"):
        A.poisson_upper_rate(0, 0)


def test_arch_rate_summary_resolves_with_enough_passages():
    def dbl(passages, events=()):
        return dict(bottom="double", outlet_width_m=0.04, passages_per_outlet=[passages // 2, passages // 2],
                    n_arch_events=len(events), arch_events=list(events))
    few = A.arch_rate_summary([dbl(2000)])
    assert not few["resolved"] and few["arches"] == 0
    # no arch in 12 000 passages: the 95 % bound 2.5e-4 excludes the seed's >= 3e-4
    many = A.arch_rate_summary([dbl(6000), dbl(6000)])
    assert many["resolved"] and not many["consistent"] and many["rate_upper"] < A.SEED_MIN_ARCH_RATE
    ev = [dict(t_s=1.0, outlet=1, duration_s=2.0, broke_by="unforced")]
    one = A.arch_rate_summary([dbl(4000, ev)])
    assert one["resolved"] and one["consistent"] and one["broke_by"] == ["unforced"]
    assert A.arch_rate_summary([dict(dbl(4000), outlet_width_m=0.03)])["n_runs"] == 0


def test_beverloo_prefactor_known_value():
    d, n = 0.007, 2.0e4
    q = 0.8 * n * math.sqrt(GRAVITY) * (0.08 - 1.5 * d) ** 1.5
    assert A.beverloo_2d_prefactor(q, 0.08, d, n) == pytest.approx(0.8, rel=1e-12)
    d_mean, n_area = A.bed_number_density(dict(n_small=3500, n_large=4000, diameter_small_m=0.006,
                                               diameter_large_m=0.0075))
    assert d_mean == pytest.approx((3500 * 0.006 + 4000 * 0.0075) / 7500)
    assert n_area == pytest.approx(0.8 / (math.pi / 4 * (3500 * 0.006 ** 2 + 4000 * 0.0075 ** 2) / 7500))
    with pytest.raises(ValueError, match="outlet_width_m"):
        A.beverloo_2d_prefactor(100.0, 0.01, 0.007, n)


def test_outlets_alternate_needs_a_run_that_can_show_it():
    base = dict(passages_per_outlet=[100, 100], discharge_time_s=1.0, discharge_end="duration", n_arch_events=0,
                arch_alternations=0)
    assert A.outlets_alternate(base) is None                                 # 1 s, no arch: untested
    assert A.outlets_alternate(dict(base, discharge_end="empty")) is False
    assert A.outlets_alternate(dict(base, n_arch_events=2, arch_alternations=1)) is True
    assert A.outlets_alternate(dict(base, passages_per_outlet=[200], discharge_end="empty")) is None


def _full_case(bottom, **kw):
    """A synthetic case with the keys of the new rows too."""
    c = _case(bottom, mass_fractions=[0.1, 0.2], n_grains=2500, seed=1, outlet_width_m=0.08,
              mean_flow_rate_grains_per_s=1300.0, n_small=1167, n_large=1333, diameter_small_m=0.006,
              diameter_large_m=0.0075, passages_per_outlet=[1000], zeta=1.0, zeta_cap=1.0,
              discharge_timestep_s=1.1e-5, settle_timestep_s=1.1e-5, cpu_time_s=100.0)
    c.update(kw)
    return c


def test_equal_mass_time_scale_and_arch_rate_rows():
    cases = [_full_case("flat", flow_rate_at_mass_fraction={"0.1": 0.30, "0.2": 0.29},
                        bottom_pressure_at_mass_fraction={"0.1": 1400.0, "0.2": 1300.0},
                        normalised_bottom_pressure={"0.1": 1.0, "0.2": 1.0}),
             _full_case("hopper", flow_rate_at_mass_fraction={"0.1": 0.25, "0.2": 0.30},
                        bottom_pressure_at_mass_fraction={"0.1": 1200.0, "0.2": 1100.0},
                        normalised_bottom_pressure={"0.1": 0.8, "0.2": 0.8}),
             _full_case("double", outlet_width_m=0.04, flow_rate_at_mass_fraction={"0.1": 0.15, "0.2": None},
                        bottom_pressure_at_mass_fraction={"0.1": 1000.0, "0.2": 900.0},
                        normalised_bottom_pressure={"0.1": 0.79, "0.2": 0.6}, passages_per_outlet=[400, 400])]
    s = A.summarize(cases)
    paper.check_rows(s.report, "test")
    v = {r["headline"]: r for r in s.report}
    # 20 %: the hopper 3 % above the flat, inside 5 %: equal, and the double never reached it
    assert v["flat_fastest_equal_mass"]["verdict"] == paper.NOT_REPRODUCED
    assert "20 %" in v["flat_fastest_equal_mass"]["note"] and "equal" in v["flat_fastest_equal_mass"]["note"]
    assert v["pressure_flat_highest_equal_mass"]["verdict"] == paper.REPRODUCED
    assert v["pressure_double_lowest_equal_mass"]["verdict"] == paper.REPRODUCED
    # 10 %: 0.79 against 0.8, inside 7 %: equal
    assert v["normalised_pressure_double_lowest"]["verdict"] == paper.NOT_REPRODUCED
    assert v["flow_time_scale"]["verdict"] == paper.NOT_REPRODUCED and "C = " in v["flow_time_scale"]["note"]
    # 800 passages without an arch cannot exclude the seed's rate
    assert v["arch_rate"]["verdict"] == paper.NOT_RESOLVED
    assert s.numbers["arch_runs"][0]["passages_per_outlet"] == [400, 400]
    assert "damping_study" not in s.numbers
    s = A.summarize(cases + [_full_case("flat", state_id="z10", zeta=10.0, zeta_cap=10.0)])
    assert [r["zeta"] for r in s.numbers["damping_study"]] == [1.0, 1.0, 1.0, 10.0]


def test_base_case_is_the_level_run():
    level_id = params_for_level("silo_bottoms_2d", "quick", {"bottom": "flat"}).state_id
    study = _full_case("flat", state_id="a_study_run", timestep_s=2e-5, level="quick")
    own = _full_case("flat", state_id=level_id, level="quick")
    assert A.base_cases([study, own])["flat"] is own
    assert A.base_cases([study])["flat"] is study


def test_damping_study_from_cases():
    rows = []
    for z, rate in ((1.0, 1.0), (10.0, 0.98), (50.7, 0.97)):
        for b, f in (("flat", 0.17), ("hopper", 0.25), ("double", 0.12)):
            rows.append(_full_case(b, state_id=f"{b}{z}", zeta=z, zeta_cap=round(z), mean_flow_rate_kg_per_s=f * rate,
                                   mean_flow_rate_grains_per_s=1000 * f * rate,
                                   n_arch_events=int(b == "double" and z > 40), discharge_timestep_s=1e-5 / z))
    d = A.damping_study_from_cases(rows)
    assert [r["zeta"] for r in d["damping_study"]][::3] == [1.0, 10.0, 50.7]
    assert set(d["damping_study"][0]) >= {"zeta", "bottom", "timestep_s", "grains_per_s",
                                          "mean_flow_rate_kg_per_s", "arched"}
    top = d["by_zeta"][-1]
    assert top["fastest"] == "hopper" and top["flat_fastest"] == "contradicted"
    assert top["slowdown_vs_lowest_zeta"]["flat"] == pytest.approx(1 / 0.97)
    assert top["arched"]["double"] and not d["by_zeta"][0]["arched"]["double"]
    assert not d["seed_time_scale_reached"] and not d["adopt_literal_damping"]     # 165 grains/s > 100
    rows_ = A.damping_report_rows(dict(d, source="test"))
    assert [r["verdict"] for r in rows_] == [paper.NOT_REPRODUCED, paper.NOT_REPRODUCED]
    assert "inconsistent with Beverloo" in rows_[0]["note"]
    slow = [dict(r, mean_flow_rate_grains_per_s=50.0) if r["zeta"] > 40 and r["bottom"] == "flat" else r for r in rows]
    assert A.damping_study_from_cases(slow)["adopt_literal_damping"]
    assert A.damping_section(d)[0].startswith("| ζ |")


def test_equal_mass_study_from_cases():
    cases = []
    for seed, jitter in ((1, 0.0), (2, 0.01), (3, -0.01)):
        for b, rate, p in (("flat", 0.30, 1400.0), ("hopper", 0.31, 1200.0), ("double", 0.15, 1000.0)):
            cases.append(_full_case(b, seed=seed, state_id=f"{b}{seed}",
                                    flow_rate_at_mass_fraction={"0.1": rate + jitter, "0.2": rate + jitter},
                                    bottom_pressure_at_mass_fraction={"0.1": p * (1 + jitter), "0.2": p},
                                    normalised_bottom_pressure={"0.1": p / 1400, "0.2": p / 1400}))
    d = A.equal_mass_from_cases(cases)
    assert d["seeds"] == {"flat": [1, 2, 3], "hopper": [1, 2, 3], "double": [1, 2, 3]}
    # flat 0.29-0.31 and hopper 0.30-0.32 overlap: equal; pressures far apart: ordered
    assert d["verdicts"]["flat_fastest_equal_mass"]["overall"] == "equal"
    assert d["verdicts"]["pressure_flat_highest_equal_mass"]["overall"] == "holds"
    assert d["verdicts"]["pressure_double_lowest_equal_mass"]["overall"] == "holds"
    rows = A.equal_mass_report_rows(dict(d, source="test"))
    assert [r["verdict"] for r in rows] == [paper.NOT_REPRODUCED, paper.REPRODUCED, paper.REPRODUCED,
                                            paper.REPRODUCED]
    assert "flat 0.29-0.31" in rows[0]["ours"]
    table = A.equal_mass_section(d)
    assert table[0].startswith("| quantity | fraction | flat | hopper | double |") and len(table) == 2 + 3 * 2


def test_double_readings_study_names_the_most_consistent_reading():
    def c(bottom, reading, seed, rate, p, arches=0, segs=None):
        return _full_case(bottom, state_id=f"{reading}{seed}", seed=seed, double_bottom_reading=reading,
                          mean_flow_rate_kg_per_s=rate, n_arch_events=arches,
                          arch_events=[dict(t_s=1.0, outlet=0, duration_s=1.0, broke_by="unforced")] * arches,
                          segment_pressure_equal_mass_Pa=segs or [p] * 10, normalised_bottom_pressure={"0.1": 0.9},
                          outlet_segments=[2, 7] if bottom == "double" else [4, 5], passages_per_outlet=[500, 500])
    cases = []
    for s in (1, 2, 3):
        cases += [c("flat", None, s, 0.30 + 0.01 * s, 1400.0 + s), c("hopper", None, s, 0.32, 1150.0 + s),
                  c("double", "w_hoppers", s, 0.16, 1160.0 + 20 * s),           # overlaps the hopper: equal
                  c("double", "flat_two_slots", s, 0.18, 1300.0, arches=1),
                  c("double", "lambda_roof", s, 0.17, 900.0 + s, arches=int(s == 2),
                    segs=[600.0, 700, 1500, 700, 800, 800, 700, 1500, 700, 600])]
    d = A.double_readings_from_cases(cases)
    crit = d["criteria"]
    assert crit["lambda_roof"] == dict(angle_45=True, lowest_pressure=True, arches=True, slower_than_flat=True,
                                       outlet_segments_high=True)
    assert crit["w_hoppers"]["lowest_pressure"] is False and crit["w_hoppers"]["arches"] is False
    assert crit["flat_two_slots"]["angle_45"] is False and crit["flat_two_slots"]["arches"] is True
    assert d["most_consistent_reading"] == "lambda_roof" and d["score"]["lambda_roof"] == 5
    (row,) = A.readings_report_rows(dict(d, source="test"))
    assert row["verdict"] == paper.REPRODUCED and row["ours"].startswith("lambda_roof (")
    assert d["readings"]["lambda_roof"]["passages"] == 3000
    # a tie names the tied readings and decides nothing
    tie = [x for x in cases if x.get("double_bottom_reading") != "lambda_roof"]
    d = A.double_readings_from_cases(tie)
    assert d["most_consistent_reading"] is None and d["tied_readings"] == ["w_hoppers", "flat_two_slots"]
    assert A.readings_section(d)[0].startswith("| reading |")


# ---- real smoke runs ------------------------------------------------------------------------------

def _smoke(tmp_path, *sets):
    cmd = [os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(REPO, "yade_scripts", "silo_bottoms_2d.py"), "--level", "smoke",
           "--out", str(tmp_path)] + sum((["--set", s] for s in sets), [])
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=170)
    assert res.returncode == 0, res.stderr[-2000:]
    runs = io.completed_runs(str(tmp_path), "silo_bottoms_2d")
    assert len(runs) == 1
    return runs[0]


def test_smoke_run_and_analyze(tmp_path):
    rec = _smoke(tmp_path, "bottom=double")
    assert rec.completed
    t = rec.time
    assert np.all(np.diff(t) <= 0.1 + 1e-9)            # >= 10 Hz
    p = params_for_level("silo_bottoms_2d", "smoke", {"bottom": "double"})
    n_created = p.n_small + p.n_large                   # from the parameters, not from the scene's bookkeeping
    assert n_created == 300 and int(rec.attrs["n_grains_bed"]) == n_created
    # independent expectation 1, exact grain balance: every created grain is either logged
    # once at the exit (ids from the grains present at the opening) or still in the silo
    f = rec.fields
    exit_ids = f["exit_id"].data.astype(int)
    initial_ids = f["initial_ids"].data.astype(int)
    assert len(set(exit_ids)) == len(exit_ids) > 0 and set(exit_ids) <= set(initial_ids)
    assert len(initial_ids) == n_created
    bal = rec.attrs["grain_balance"]
    assert bal["created"] == n_created and bal["discharged"] == len(exit_ids)
    assert bal["in_scene"] + len(exit_ids) == n_created and bal["removed"] == bal["left_uncounted"] == 0
    # independent expectation 2, mass: the logged exit masses are the sphere masses
    # ρ π d³ / 6 of the grains that left (radii from the opening), to float rounding (1e-12)
    radius = dict(zip(initial_ids, f["initial_radii"].data))
    expected = sum(p.density_kg_m3 * math.pi / 6 * (2 * radius[i]) ** 3 for i in exit_ids)
    assert float(np.sum(f["exit_mass"].data)) == pytest.approx(expected, rel=1e-12)
    assert rec.attrs["bed_mass_kg"] == pytest.approx(
        sum(p.density_kg_m3 * math.pi / 6 * (2 * r) ** 3 for r in f["initial_radii"].data), rel=1e-12)
    seg = rec.series("bottom_segment_normal_force")
    assert seg.shape[1] == 10
    # before the opening the bed rests on bottom + lids: the segments carry part of its
    # weight (bounds 0.2-1.5 W: the lids carry the rest, the bed is not fully at rest)
    t_open = rec.attrs["outlet_open_time_s"]
    weight = rec.attrs["bed_mass_kg"] * GRAVITY
    static = seg[(t > t_open - 0.05) & (t <= t_open)].mean(axis=0).sum()
    assert 0.2 * weight < static < 1.5 * weight
    c = A.analyze_run(rec)
    # JSON-safe values; the equal-mass numbers are {fraction: value} maps (the keys)
    assert all(isinstance(v, (int, float, str, bool, list, dict, type(None))) for v in c.values()), \
        {k: type(v).__name__ for k, v in c.items()}
    assert json.loads(json.dumps(c)) == c
    for key in ("flow_rate_at_mass_fraction", "bottom_pressure_at_mass_fraction", "normalised_bottom_pressure"):
        assert set(c[key]) == {"0.1", "0.2", "0.3", "0.4"}, key
    assert c["double_bottom_reading"] == "w_hoppers" and sum(c["passages_per_outlet"]) == len(exit_ids)
    assert c["discharged_mass_kg"] == pytest.approx(expected, rel=1e-12)
    s = pipeline.analyze_scenario(str(tmp_path), "silo_bottoms_2d")
    assert [c["bottom"] for c in s["cases"]] == ["double"]
    c = s["cases"][0]
    for h in A.HEADLINES:
        assert h.key in c
    assert c["mean_flow_rate_kg_per_s"] > 0
    assert s["cpu_time_s"] > 0 and s["particle_steps_per_s"] > 0
    assert s["figures"] and all((tmp_path / f).exists() for f in s["figures"])
    assert "silo_bottoms_2d/figures/double_outlet_timeline.png" in s["figures"]
    assert os.path.exists(io.summary_path(str(tmp_path), "silo_bottoms_2d"))


def test_smoke_narrow_outlets_arch(tmp_path):
    """Two 16 mm outlets (2-3 grains wide) arch at once: the scene stores an arch snapshot
    per outlet and the analysis finds a chain of touching grains across each; the arching
    study builds from that run and reaches the report."""
    rec = _smoke(tmp_path, "bottom=double", "outlet_width_double_m=0.016")
    c = A.analyze_run(rec)
    ev = c["arch_events"]
    assert sorted(e["outlet"] for e in ev) == [0, 1]
    # both outlets arched and the bed came to rest: the run stops as jammed, not at its duration
    assert c["discharge_end"] == "jammed"
    assert all(e["ongoing"] for e in ev)
    rows = rec.fields["arch_snapshot_grains"].data
    centres = rec.fields["outlet_centres"].data
    for e in ev:
        assert e["n_arch_grains"] >= 2
        g = rows[np.isin(rows[:, 1], e["arch_grain_ids"])]
        xc = centres[e["outlet"]]
        # the arch spans the 16 mm outlet and sits on it (its top below 3 large diameters)
        assert (g[:, 2] - g[:, 4]).min() < xc - 0.008 < xc + 0.008 < (g[:, 2] + g[:, 4]).max()
        assert 0 < e["arch_top_m"] < 3 * 0.0075
    s = pipeline.analyze_scenario(str(tmp_path), "silo_bottoms_2d")
    assert "silo_bottoms_2d/figures/arches.png" in s["figures"]
    # the study, built as pipeline.build_study does (this run is not a row of its table)
    study = A.STUDIES["arches"].build([rec])
    (row,) = study["runs"]
    assert row["discharge_end"] == "jammed" and row["grains_before_first_arch"] == [0, 0]
    assert study["by_outlet_width"][0]["runs_jammed"] == 1
    assert abs(row["outlet_over_d_large"] - 0.016 / 0.0075) < 1e-12
    paths = F.draw_study("arches", io.figure_dir(str(tmp_path), "silo_bottoms_2d"), [rec], study)
    assert len(paths) == 4 and all(os.path.exists(p) for p in paths)
    io.write_json(io.study_path(str(tmp_path), "silo_bottoms_2d", "arches"), io.json_safe(study))
    # the report now carries the study's row, from this folder's study
    rows = [r for r in pipeline.analyze_scenario(str(tmp_path), "silo_bottoms_2d")["report"]
            if r["headline"] == "arch_study_alternation"]
    assert len(rows) == 1 and "this results folder" in rows[0]["ours"] and "D = 16 mm" in rows[0]["ours"]
    # a study without a double-bottom run is refused
    with pytest.raises(ValueError, match="runs: no double-bottom run"):
        A.build_arches([])


# ---- YADE: the damped critical step, the damping switch, the Λ roof, bad input ------------------

STABILITY_SCRIPT = r'''
import json, math, sys
import yade
from yade import utils
from yade.wrapper import *
O = yade.wrapper.Omega()
out = []
for m, k, c, frac in json.loads(sys.argv[1]):
    O.reset()
    r = (3 * m / (4 * math.pi * 1033.0)) ** (1 / 3)
    mat = ViscElMat(kn=2 * k, ks=2 * k, cn=2 * c, cs=0.0, density=1033.0)   # contact: k, c in series
    O.materials.append(mat)
    a = O.bodies.append(utils.sphere((0, 0, 0), r, material=mat, fixed=True))
    b = O.bodies.append(utils.sphere((0, 0, 2 * r - 1.01 * m * 9.81 / k), r, material=mat))   # 1 % too deep
    O.bodies[b].state.blockedDOFs = "xyXYZ"
    O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()], verletDist=0.001),
                 InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                                 [Law2_ScGeom_ViscElPhys_Basic()]),
                 NewtonIntegrator(gravity=(0, 0, -9.81), damping=0.0)]
    O.dt = frac
    vmax = 0.0
    for i in range(100):
        O.run(200, True)
        vmax = max(vmax, abs(O.bodies[b].state.vel[2]))
    out.append(vmax)
print("RESULT " + json.dumps(out))
'''


def test_damped_critical_step_matches_yades_integrator(tmp_path):
    """A grain resting on a fixed grain, pressed 1 % too deep: at 0.97 of the single-contact
    limit (2/ω0)(sqrt(1+ζ²) − ζ) YADE's leapfrog lets it settle, at 1.03 the perturbation
    grows (bounded by the law's no-tension cut-off) — for the critical, a 10x and the seed's
    literal dashpot of the grain–wall pair."""
    cases = []
    for cap in (1.0, 10.0, 51.0):
        p = SiloBottoms2DParams(max_damping_ratio=cap)
        c = p.contact_damping()["cn_wall_used"]
        k = p.wall_contact_stiffness()[0]
        limit = damped_single_contact_limit_s(M_SMALL, k, c)
        assert limit == pytest.approx(2 * p.damped_critical_timestep_s(), rel=1e-4) or cap == 51.0
        cases += [(M_SMALL, k, c, 0.97 * limit), (M_SMALL, k, c, 1.03 * limit)]
    script = tmp_path / "stability.py"
    script.write_text(STABILITY_SCRIPT)
    res = subprocess.run([os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x", str(script),
                          json.dumps(cases)], capture_output=True, text=True, timeout=170, cwd=str(tmp_path))
    assert res.returncode == 0, res.stderr[-2000:]
    vmax = json.loads(res.stdout.split("RESULT ")[1].splitlines()[0])
    for below, above in zip(vmax[0::2], vmax[1::2]):
        assert below < 1e-6            # m/s: settled (the 1 % push is ~1e-5 m/s at most)
        assert above > 20 * below      # growing


def _scene(tmp_path, *sets, level="smoke"):
    cmd = [os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(REPO, "yade_scripts", "silo_bottoms_2d.py"), "--level", level,
           "--out", str(tmp_path)] + sum((["--set", s] for s in sets), [])
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=170)


@pytest.mark.parametrize("sets,name", [
    (("max_damping_ratio=0",), "max_damping_ratio"),
    (("max_damping_ratio=10", "settle_damping_ratio=10"), "timestep_fraction"),
    (("bottom=double", "double_shape=lambda_roof", "roof_base_width_m=0.2"), "roof_base_width_m"),
])
def test_scene_refuses_bad_damping_and_roof(tmp_path, sets, name):
    res = _scene(tmp_path / "out", *sets)
    assert res.returncode == 2
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {name}: "), res.stderr[-1500:]
    written = [f for _, _, files in os.walk(tmp_path) for f in files]
    assert written == []


def test_smoke_damping_switch(tmp_path):
    """Settled at critical damping, raised to zeta = 3 at the end of settling: every contact of
    the discharge carries the series value of the new materials (those made before the switch
    set by hand, those made after by YADE's Ip2), the step is half the damped critical step,
    and the bed still carries its weight before the opening."""
    rec = _smoke(tmp_path, "bottom=flat", "max_damping_ratio=3")
    p = params_for_level("silo_bottoms_2d", "smoke", {"bottom": "flat", "max_damping_ratio": 3})
    a = rec.attrs
    assert a["settle_timestep_s"] == pytest.approx(p.timestep()) and a["settle_damping_ratio_grain"] == 1.0
    assert a["timestep_s"] == a["discharge_timestep_s"] == pytest.approx(0.5 * p.damped_critical_timestep_s())
    assert a["damping_switched_contacts"] > 100
    zeta = p.contact_damping()["zeta_grain"]
    assert zeta == pytest.approx(3.0) and a["damping_ratio_grain"] == pytest.approx(3.0)
    c_gg = 3.0 * 2 * math.sqrt(M_SMALL / 2 * p.kn_grain_N_m)
    lo, hi = a["contact_cn_grain_range_N_s_per_m"]
    assert lo == hi == pytest.approx(c_gg, rel=1e-12)
    lo, hi = a["contact_cn_wall_range_N_s_per_m"]
    assert lo == hi == pytest.approx(2 * c_gg, rel=1e-5)       # rigid wall in series: 2 x grain-grain
    assert [ph["name"] for ph in a["phases"]] == ["settle", "relax", "discharge"]
    t = rec.time
    seg = rec.series("bottom_segment_normal_force")
    t_open = a["outlet_open_time_s"]
    static = seg[(t > t_open - 0.05) & (t <= t_open)].mean(axis=0).sum()
    assert 0.2 * a["bed_mass_kg"] * GRAVITY < static < 1.5 * a["bed_mass_kg"] * GRAVITY
    c = A.analyze_run(rec)
    assert c["zeta"] == pytest.approx(3.0) and c["discharged_mass_kg"] > 0
    assert c["discharge_timestep_s"] < c["settle_timestep_s"]


def test_smoke_lambda_roof(tmp_path):
    """The Λ-roof double bottom: grains leave through both outlets, the outlet segments and
    the walls beside each outlet come from its mesh, the bed rests on the floor and the roof."""
    rec = _smoke(tmp_path, "bottom=double", "double_shape=lambda_roof")
    a, f = rec.attrs, rec.fields
    assert a["double_bottom_reading"] == "lambda_roof"
    assert list(f["outlet_segments"].data) == [2, 7]
    assert np.allclose(a["outlet_wall_angles_deg"], [[0.0, 45.0], [45.0, 0.0]])
    prof = f["bottom_profile_xz"].data
    assert np.nanmax(prof[:, 1]) == pytest.approx(0.08)
    c = A.analyze_run(rec)
    assert c["double_bottom_reading"] == "lambda_roof"
    assert all(n > 0 for n in c["passages_per_outlet"])
    assert c["bottom_pressure_at_mass_fraction"]["0.1"] > 0
    # at rest the floor and the roof carry part of the weight (the lids the rest)
    t = rec.time
    seg = rec.series("bottom_segment_normal_force")
    static = seg[(t > a["outlet_open_time_s"] - 0.05) & (t <= a["outlet_open_time_s"])].mean(axis=0).sum()
    assert 0.2 * a["bed_mass_kg"] * GRAVITY < static < 1.5 * a["bed_mass_kg"] * GRAVITY
    # every grain of the bed rests above the profile at the opening (overlaps are < 1 mm)
    lines = SiloBottoms2DParams(bottom="double", double_shape="lambda_roof").bottom_profile()[0]
    x, z = f["initial_positions_xz"].data.T
    assert np.all(z - f["initial_radii"].data > profile_height(x, lines) - 1e-3)
