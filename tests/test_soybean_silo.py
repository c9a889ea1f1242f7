"""soybean_silo: clump template, parameters, analysis on synthetic data with known
answers, the scenario interface (paper values, headlines, report rows and their
verdicts), tables, and real smoke runs through YADE (subprocess) + the pipeline."""
import glob
import json
import math
import os
import subprocess

import numpy as np
import pytest

from analysis import discharge, io, paper, pipeline, scenario, timeseries
from analysis import soybean_silo as A
from silolib.constants import GRAVITY
from silolib.geometry import holed_tube
from silolib.params import params_for_level
from silolib.params.soybean_silo import CLUMP_VOLUME_OVER_BOX, LEVELS, SoybeanSiloParams
from silolib.particles import soybean_clump, union_volume_and_inertia
from silolib.tables import read_table

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEED_TEXT = sorted(glob.glob(os.path.join(REPO, "..", "shared", "seeds", "001_*.txt")))
SEED_DIMS = (6.8e-3, 7.0e-3, 5.8e-3)


# ---------------------------------------------------------------------------------------------
# clump template
# ---------------------------------------------------------------------------------------------
def grid_union(centres, radii, n=160):
    """Independent estimate: midpoint rule on an n³ grid over the bounding box."""
    c, r = np.asarray(centres, float), np.asarray(radii, float)
    lo, hi = (c - r[:, None]).min(0), (c + r[:, None]).max(0)
    axes = [lo[i] + (hi[i] - lo[i]) * (np.arange(n) + 0.5) / n for i in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    P = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    inside = np.zeros(len(P), bool)
    for ci, ri in zip(c, r):
        inside |= ((P - ci) ** 2).sum(1) <= ri * ri
    dv = np.prod((hi - lo) / n)
    q = P[inside]
    com = q.mean(0)
    d = q - com
    inertia = dv * (np.eye(3) * (d * d).sum() - d.T @ d)
    return inside.sum() * dv, com, inertia


@pytest.fixture(scope="module")
def seed_clump():
    return soybean_clump(*SEED_DIMS)


def test_clump_extents_are_the_seed_dimensions(seed_clump):
    c, r = seed_clump.relative_positions, seed_clump.radii
    ext = (c + r[:, None]).max(0) - (c - r[:, None]).min(0)
    assert np.allclose(sorted(ext), sorted(SEED_DIMS), atol=1e-12)
    assert np.allclose(r, SEED_DIMS[2] / 2)
    assert len(r) == 4


def test_clump_volume_and_inertia_against_grid_integration(seed_clump):
    vol, com, inertia = grid_union(seed_clump.relative_positions, seed_clump.radii)
    assert seed_clump.volume_m3 == pytest.approx(vol, rel=3e-3)
    assert np.allclose(com, 0.0, atol=2e-5)          # centres shifted to the MC centre of mass
    assert np.sort(seed_clump.inertia_per_density) == pytest.approx(np.sort(np.linalg.eigvalsh(inertia)), rel=1e-2)
    # overlapping members: the union is much smaller than the sum of the spheres
    assert seed_clump.volume_m3 < 0.55 * 4 * (4 / 3) * math.pi * 0.0029 ** 3
    # the ratio used by the parameter set's grain-count estimate
    assert seed_clump.volume_m3 / np.prod(SEED_DIMS) == pytest.approx(CLUMP_VOLUME_OVER_BOX, rel=5e-3)
    # seed: 13.7 kg is "about 79 k grains"
    assert 13.7 / seed_clump.mass(1200.0) == pytest.approx(79e3, rel=0.03)


def test_clump_non_overlapping_limit_is_analytic():
    c = 1e-3
    t = soybean_clump(20 * c, 20 * c, c, n_samples=2_000_000)
    r = c / 2
    m1 = 4 / 3 * math.pi * r ** 3
    assert t.volume_m3 == pytest.approx(4 * m1, rel=0.01)
    xa = 10 * c - r
    # principal moments / density: two spheres on each in-plane axis at distance xa
    i_in = 4 * 0.4 * m1 * r * r + 2 * m1 * xa * xa      # about x (or y): the pair on the other axis
    i_z = 4 * 0.4 * m1 * r * r + 4 * m1 * xa * xa
    assert np.sort(t.inertia_per_density) == pytest.approx(sorted([i_in, i_in, i_z]), rel=0.02)


def test_monte_carlo_converges_to_single_sphere():
    vol, com, inertia = union_volume_and_inertia([[0, 0, 0]], [1.0], 400_000, seed=3)
    assert vol == pytest.approx(4 / 3 * math.pi, rel=3e-3)
    assert np.diag(inertia) == pytest.approx([8 / 15 * math.pi] * 3, rel=1e-2)


# ---------------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------------
def test_defaults_are_table1():
    p = SoybeanSiloParams()
    assert (p.density_kg_m3, p.poisson, p.shear_modulus_Pa) == (1200.0, 0.25, 1.04e6)
    assert (p.restitution_grain, p.restitution_wall, p.friction_grain, p.friction_wall,
            p.rolling_friction) == (0.4, 0.48, 0.57, 0.32, 0.01)
    assert (p.silo_diameter_m, p.silo_height_m, p.outlet_diameter_m, p.hopper_angle_deg) == (0.24, 0.52, 0.07, 45.0)
    assert p.grain_mass_kg == 13.7 and p.coarse_grain_factor == 1.0
    assert len(p.band_edges_m()) == 7
    assert p.estimated_grain_count() == pytest.approx(78e3, rel=0.03)


@pytest.mark.parametrize("row, field", [
    ({"tube": True, "tube_diameter_m": 0.23}, "tube_diameter_m"),
    ({"outlet_diameter_m": 0.24}, "outlet_diameter_m"),
    ({"outlet_diameter_m": 0.3}, "outlet_diameter_m"),
    ({"grain_mass_kg": float("nan")}, "grain_mass_kg"),
    ({"grain_mass_kg": 40.0}, "grain_mass_kg"),
    ({"shear_modulus_Pa": -1}, "shear_modulus_Pa"),
    ({"coarse_grain_factor": 5.0}, "coarse_grain_factor"),
    ({"tube": True, "tube_outlet_clearance_m": 0.001}, "tube_outlet_clearance_m"),
    ({"tube": True, "tube_hole_size_m": 0.006}, "tube_hole_size_m"),          # 6 mm holes, 7 mm grains
    ({"tube": True, "coarse_grain_factor": 3.7}, "tube_diameter_m"),          # bore 50 mm < 2 x 25.9 mm
    ({"pressure_ring_height_m": 0.0}, "pressure_ring_height_m"),
    ({"pressure_ring_height_m": -0.01}, "pressure_ring_height_m"),
    ({"pressure_ring_height_m": 0.03}, "pressure_ring_height_m"),             # thin rings: <= 20 mm
    ({"pressure_ring_top_m": 0.30}, "pressure_ring_top_m"),                   # the bed reaches ~0.47 m
    ({"pressure_ring_top_m": 0.60}, "pressure_ring_top_m"),                   # above the rim
    ({"rest_ke_per_grain_J": -1e-8}, "rest_ke_per_grain_J"),
    ({"rest_ke_per_grain_J": 0.0}, "rest_ke_per_grain_J"),
    ({"rest_max_speed_m_s": -0.01}, "rest_max_speed_m_s"),
    ({"rest_hold_s": 0.0}, "rest_hold_s"),
    ({"tube": True, "tube_hole_rows": 8}, "tube_hole_rows"),
    ({"pressure_band_edges_mm": "60,20"}, "pressure_band_edges_mm"),
    ({"pressure_band_edges_mm": "20,600"}, "pressure_band_edges_mm"),
    ({"restitution_grain": 1.5}, "restitution_grain"),
    ({"poisson": 0.5}, "poisson"),
    ({"fill_mode": "drop"}, "fill_mode"),
    ({"pour_inlet_radius_m": 0.12}, "pour_inlet_radius_m"),
    ({"pour_inlet_radius_m": 0.001}, "pour_inlet_radius_m"),
    ({"pour_mass_rate_kg_s": 50.0}, "pour_mass_rate_kg_s"),
    ({"tube": True, "pour_mass_rate_kg_s": 3.0}, "pour_mass_rate_kg_s"),   # tubular: the bore takes ~1 kg/s
    ({"pour_drop_height_m": -0.1}, "pour_drop_height_m"),
    ({"sector_deg": 45.0}, "sector_deg"),
    ({"sector_deg": 90.0, "tube": True, "pour_into_tube": False, "tube_hole_columns": 3},
     "tube_hole_columns"),                                        # not symmetric about the plane at 90 deg
    ({"sector_deg": 90.0, "grain_mass_kg": 0.01}, "grain_mass_kg"),               # 57 clumps, 14 in the quarter
])
def test_bad_parameters_name_the_field(row, field):
    with pytest.raises(ValueError, match=field):
        params_for_level("soybean_silo", "full", row)


def test_misspelt_parameter_is_refused():
    with pytest.raises(ValueError, match="did you mean 'tube'"):
        params_for_level("soybean_silo", "quick", {"tub": "True"})


def _tube_wall_cells(p, n_columns):
    """(angle [rad], height [m]) of the centres of the wall cells of the holed tube of
    parameter set ``p`` with ``n_columns`` hole columns (as the scene builds it): each
    (angle, z) grid cell is two triangles, both give the cell's centre; a hole is a
    missing cell."""
    mesh = holed_tube(p.tube_diameter_m, p.tube_outlet_clearance_m, p.silo_height_m,
                      hole_size=p.tube_hole_size_m, hole_rows=p.tube_hole_rows, hole_columns=n_columns,
                      first_row_z=p.tube_first_row_m, row_spacing=p.tube_row_spacing_m, n_segments=24)
    v = mesh.vertices[mesh.faces]                                   # (n_faces, 3 vertices, xyz)
    th = np.arctan2(v[:, :, 1], v[:, :, 0])
    d = (th - th[:, :1] + math.pi) % (2 * math.pi) - math.pi        # unwrapped about the first vertex
    mid = th[:, 0] + 0.5 * (d.min(axis=1) + d.max(axis=1))
    return mid, 0.5 * (v[:, :, 2].min(axis=1) + v[:, :, 2].max(axis=1))


def _mirrored_onto_itself(p, n_columns, plane_deg):
    """Whether the tube's faces map onto themselves in the mirror plane through the axis at
    ``plane_deg`` (theta -> 2 plane - theta): the holes are then mirror-symmetric."""
    th, z = _tube_wall_cells(p, n_columns)
    image = 2 * math.radians(plane_deg) - th

    def cells(a):
        return set(zip(np.round(np.cos(a), 6) + 0.0, np.round(np.sin(a), 6) + 0.0, np.round(z, 6)))
    return cells(th) == cells(image)


def test_hole_columns_mirror_symmetry():
    """A sector's mirror planes (theta = 0 and theta = sector_deg) must be planes of
    symmetry of the tube's holes: the parameter check accepts exactly the column counts
    whose hole pattern maps onto itself in both planes."""
    ok = dict(tube=True, pour_into_tube=False)
    for n in (2, 4):     # quarter: even n is symmetric about 0 and 90 deg
        q = params_for_level("soybean_silo", "full", dict(ok, sector_deg=90.0, tube_hole_columns=n))
        assert _mirrored_onto_itself(q, n, 0.0) and _mirrored_onto_itself(q, n, 90.0)
    for n in (3, 5):     # odd n: symmetric about 0 only, so a quarter refuses it and a half takes it
        h = params_for_level("soybean_silo", "full", dict(ok, sector_deg=180.0, tube_hole_columns=n))
        assert _mirrored_onto_itself(h, n, 0.0) and _mirrored_onto_itself(h, n, 180.0)
        assert not _mirrored_onto_itself(h, n, 90.0)
        with pytest.raises(ValueError, match="tube_hole_columns: .* not symmetric about the mirror plane at 90"):
            params_for_level("soybean_silo", "full", dict(ok, sector_deg=90.0, tube_hole_columns=n))


def test_sector_parameter_keeps_stored_runs_identity():
    """sector_deg, timestep_safety and verlet_distance_over_radius were added after runs
    were stored: at their legacy values they are left out of state_id.  The wall's ring
    field and the rest criterion changed the scene (a finer wall mesh, a settle to rest),
    so every run made before them is another state: the quick runs of 2026-12-13 are no
    longer this physics, and no parameter value brings them back."""
    before = {"sector_deg": 360, "timestep_safety": 0.5, "verlet_distance_over_radius": 0.1}
    whole = params_for_level("soybean_silo", "quick", dict(before, tube=False))
    explicit = params_for_level("soybean_silo", "quick", dict(tube=False, verlet_distance_over_radius=0.1))
    assert whole.state_id == explicit.state_id                        # the legacy values leave the hash
    assert whole.state_id != "f285f86e7539ea3c"                       # the 2026-12-13 run: old scene
    assert params_for_level("soybean_silo", "quick", {"tube": False}).state_id != whole.state_id   # Verlet 0.3
    quarter = params_for_level("soybean_silo", "quick", {"tube": False, "sector_deg": 90})
    assert quarter.sector_deg == 90.0 and quarter.state_id != whole.state_id
    assert quarter.sector_fraction == 0.25
    assert quarter.estimated_simulated_grain_count() == pytest.approx(0.25 * quarter.estimated_grain_count(), abs=1)
    # the whole-silo pour rate, into a quarter of the inlet column: the same capacity per area
    assert quarter.pour_mass_rate_kg_s <= quarter.pour_capacity_kg_s() < whole.pour_capacity_kg_s()


def test_levels_and_tables():
    for level in ("smoke", "quick", "reference", "full"):
        assert set(LEVELS[level]["run"]) >= {"settle_time_s", "lattice_settle_time_s", "static_time_s",
                                             "max_discharge_time_s", "snapshot_period_s"}
        header, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", f"soybean_silo.{level}.table"))
        assert "description" in header and "level" in header
        # the quick level runs the no-tube case only (its tube cannot pass the grains)
        assert {r["tube"] for r in rows} == ({"False"} if level == "quick" else {"False", "True"})
        for r in rows:
            assert r["level"] == level
            params_for_level("soybean_silo", level,
                             {k: v for k, v in r.items() if k not in ("description", "level")})
    # the reference level: two seeds per case, the tube passable as the seed's, filled through it
    _, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", "soybean_silo.reference.table"))
    assert sorted((r["tube"], r["seed"]) for r in rows) == [("False", "1"), ("False", "2"), ("True", "1"),
                                                            ("True", "2")]
    ref = params_for_level("soybean_silo", "reference", {"tube": True})
    assert ref.tube_passable() and ref.tubular_filling and ref.coarse_grain_factor == 2.0
    assert ref.tube_bore_over_grain == pytest.approx(0.05 / 7e-3, rel=1e-9)     # 7.1 grain sizes, the seed's
    assert ref.tube_hole_over_grain == pytest.approx(0.025 / 7e-3, rel=1e-9)    # 3.6
    assert LEVELS["reference"]["run"]["discharge_target_mass_kg"] >= 2.6         # past the mass -> funnel change
    assert not params_for_level("soybean_silo", "quick", {"tube": True}).tube_passable()
    # the quick level pours (over the tube at s = 2.5, see docs); the full level pours into the tube
    q = params_for_level("soybean_silo", "quick", {"tube": True})
    assert q.fill_mode == "pour" and not q.tubular_filling and q.coarse_grain_factor == 2.5
    f = params_for_level("soybean_silo", "full", {"tube": True})
    assert f.fill_mode == "pour" and f.tubular_filling
    assert f.pour_mass_rate_kg_s <= f.pour_capacity_kg_s()
    assert params_for_level("soybean_silo", "quick", {"fill_mode": "lattice"}).state_id != \
        params_for_level("soybean_silo", "quick", {}).state_id
    # tube changes the physics identity, the level's run lengths do not
    a = params_for_level("soybean_silo", "quick", {"tube": False})
    b = params_for_level("soybean_silo", "quick", {"tube": True})
    assert a.state_id != b.state_id
    # every study table's rows are valid parameter sets at their level; rows shared with the
    # reference table have its state_ids
    ref_ids = {params_for_level("soybean_silo", "reference", {"tube": t, "seed": "1"}).state_id
               for t in ("False", "True")}
    for study in A.STUDIES:
        ids = pipeline.study_state_ids("soybean_silo", study)
        assert len(ids) == len(set(ids)) >= 2
        assert ref_ids & set(ids), study


def test_ring_layout_of_the_parameters():
    """The scene's rings: every pressure_ring_height_m from the transition (85 mm exactly an
    edge), the band edges on top, none taller than the ring height, up to pressure_ring_top_m."""
    p = params_for_level("soybean_silo", "quick", {})
    e = p.ring_edges_m()
    assert e[0] == 0.0 and e[-1] == pytest.approx(p.pressure_ring_top_m)
    assert np.any(np.isclose(e, 0.085, atol=1e-12))
    assert np.all(np.diff(e) <= p.pressure_ring_height_m + 1e-12) and np.all(np.diff(e) > 0)
    for b in p.band_edges_m():
        assert np.any(np.isclose(e, b, atol=1e-12))
    assert p.estimated_bed_top_m() == pytest.approx(0.085 + (13.7 / 720 - 0.0017648) / (math.pi * 0.0144), rel=1e-3)


# ---------------------------------------------------------------------------------------------
# analysis on synthetic data
# ---------------------------------------------------------------------------------------------
def test_overpressure_known_answer():
    t = np.arange(0, 2.0, 0.001)
    ps = np.array([300.0, 800.0, 600.0])
    P = np.tile(ps, (len(t), 1))
    t_open = 1.0
    # band 1 rises to 1.2 x static for 0.2 s after the opening, band 0 to 1.5 x
    P[(t > 1.1) & (t < 1.3), 1] *= 1.2
    P[(t > 1.1) & (t < 1.3), 0] *= 1.5
    p_ns = A.static_pressure(t, P, 0.5, 0.99)
    assert p_ns == pytest.approx(ps)
    p_nd = A.dynamic_max_pressure(t, P, t_open, smooth_s=0.05)
    assert p_nd == pytest.approx([450.0, 960.0, 600.0], rel=1e-9)
    op = A.overpressure_coefficient(p_ns, p_nd)
    assert op.gamma == pytest.approx(1.2)
    assert op.band_of_max_static == 1 and op.band_of_max_gamma == 0
    assert op.gamma_per_band == pytest.approx([1.5, 1.2, 1.0])
    # a one-sample spike of +4200 Pa is spread over the ~50 samples of the 0.05 s window
    P2 = np.tile(ps, (len(t), 1))
    P2[1500, 1] = 5000.0
    assert A.dynamic_max_pressure(t, P2, t_open, smooth_s=0.05)[1] == pytest.approx(800 + 4200 / 51, rel=0.01)
    with pytest.raises(ValueError, match="p_static"):
        A.overpressure_coefficient([0, 0], [1, 1])
    with pytest.raises(ValueError, match="NaN"):
        A.overpressure_coefficient([1, np.nan], [1, 1])


def synthetic_slice(v_wall, v_centre, R=0.12, heights=(0.1, 0.2), per_cell=3, seed=0):
    rng = np.random.default_rng(seed)
    pos, vel = [], []
    for h in heights:
        for _ in range(per_cell):
            for x, v in ((R - 0.01, v_wall), (-(R - 0.01), v_wall), (0.003, v_centre), (0.06, 5.0)):
                pos.append((x, rng.uniform(-0.01, 0.01), h + rng.uniform(-0.01, 0.01)))
                d = rng.standard_normal(3)
                vel.append(v * d / np.linalg.norm(d))
    return np.array(pos), np.array(vel)


def test_mfi_known_answer():
    pos, vel = synthetic_slice(0.02, 0.1)
    vw, vc = A.mfi_cell_speeds(pos, vel, 0.12, [0.1, 0.2, 0.3])
    assert vw[:2] == pytest.approx([0.02, 0.02]) and vc[:2] == pytest.approx([0.1, 0.1])
    assert np.isnan(vw[2]) and np.isnan(vc[2])           # empty cells
    assert A.mass_flow_index(vw, vc)[:2] == pytest.approx([0.2, 0.2])
    assert A.flow_regime(0.2) == "funnel" and A.flow_regime(0.5) == "mass"
    assert math.isnan(A.mass_flow_index(0.01, 0.0))    # bed at rest
    with pytest.raises(ValueError, match="mfi"):
        A.flow_regime(float("nan"))
    # time series: two snapshots, MFI 0.2 then 0.8
    p1, v1 = synthetic_slice(0.02, 0.1, seed=1)
    p2, v2 = synthetic_slice(0.08, 0.1, seed=2)
    t, mfi, by_h, _, _ = A.mfi_time_series([0.0, 1.0], [0, len(p1), len(p1) + len(p2)],
                                           np.vstack([p1, p2]), np.vstack([v1, v2]), 0.12, [0.1, 0.2])
    assert mfi == pytest.approx([0.2, 0.8])
    assert by_h.shape == (2, 2)


def test_discharge_time_exact_and_extrapolated():
    t = np.linspace(0, 10, 1001)
    m = np.minimum(1.5 * t, 12.0)                      # 1.5 kg/s, 12 kg bed
    d = A.discharge_time(t, m, 12.0, fraction=0.95)
    assert not d.extrapolated and d.time_s == pytest.approx(0.95 * 12 / 1.5, abs=0.011)
    cut = t <= 2.0                                      # run stopped after 2 s
    d2 = A.discharge_time(t[cut], m[cut], 12.0, fraction=0.95)
    assert d2.extrapolated and d2.time_s == pytest.approx(7.6, rel=1e-6)
    assert d2.flow_rate_kg_per_s == pytest.approx(1.5)
    # Beverloo rescaling: equal grains -> unchanged; coarser grains flow slower
    assert A.beverloo_time_to_grain_size(8.0, 0.07, 0.0065, 0.0065) == pytest.approx(8.0)
    w1 = discharge.beverloo_orifice_flow_rate(720, 0.07, 0.0065)
    w2 = discharge.beverloo_orifice_flow_rate(720, 0.07, 0.0163)
    assert A.beverloo_time_to_grain_size(8.0, 0.07, 0.0163, 0.0065) == pytest.approx(8.0 * w2 / w1)
    assert w1 == pytest.approx(0.58 * 720 * math.sqrt(GRAVITY) * (0.07 - 1.5 * 0.0065) ** 2.5)


def test_longest_outflow_pause_flags_a_clog():
    # steady exits every 0.01 s from 0.05 s (the first clumps' fall does not count)
    assert A.longest_outflow_pause(np.arange(0.05, 0.595, 0.01), 0.0, 0.6) == pytest.approx(0.01)
    assert A.outlet_state(0.01, 0.6) == "flowing"
    # ten clumps then an arch: the outflow stops for the rest of the record
    assert A.longest_outflow_pause([0.08, 0.09, 0.1, 0.12], 0.0, 0.6) == pytest.approx(0.48)
    assert A.outlet_state(0.48, 0.6) == "clogged"
    # an arch that breaks after 0.1 s
    assert A.longest_outflow_pause([0.1, 0.11, 0.21, 0.22, 0.595], 0.0, 0.6) == pytest.approx(0.375)
    assert A.outlet_state(0.096, 0.6) == "intermittent"
    assert A.longest_outflow_pause([], 0.0, 0.6) == pytest.approx(0.6)


def test_pressure_smoothing_is_the_shared_moving_average():
    """No local copy: the module uses analysis.timeseries.moving_average, and the band
    pressure of a single band (1D) is smoothed like a column of a 2D array."""
    assert A.moving_average is timeseries.moving_average
    t = np.arange(10.0)
    y = np.arange(10.0)
    assert A.moving_average(t, y, 2.0)[5] == pytest.approx(5.0)
    assert A.moving_average(t, y, 2.0)[0] == pytest.approx(0.5)          # edge: mean of samples 0 and 1
    assert A.dynamic_max_pressure(t, y, 0.0, smooth_s=2.0) == pytest.approx([8.5])   # (8 + 9) / 2 at the end


# ---------------------------------------------------------------------------------------------
# the scenario interface: paper values, headlines, summary and report rows
# ---------------------------------------------------------------------------------------------
def test_module_implements_the_interface():
    assert scenario.check_module(A, "soybean_silo") is A
    assert scenario.analysis_module("soybean_silo") is A
    for name, entry in A.PAPER.items():
        assert entry.source.startswith("seed 001, "), name
        assert any(w in entry.source for w in ("Fig.", "Figs.", "Sec.", "eq.")), name


def test_headlines_are_those_of_the_stored_sweep():
    """The speed-against-error summary stored in docs/ was made with these headlines:
    same keys, labels, units and order (the sweep compares them row by row)."""
    with open(os.path.join(REPO, "docs", "speed_error", "soybean_silo.json")) as f:
        stored = json.load(f)
    assert [[h.key, h.label, h.unit] for h in A.HEADLINES] == stored["headlines"]
    assert all(h.in_max for h in A.HEADLINES)
    for finding in stored.get("findings", []):
        assert set(finding) == {"title", "text", "source"} and all(finding.values())


@pytest.mark.skipif(not SEED_TEXT, reason="seed 001 text not next to the repository (../shared/seeds)")
def test_paper_values_are_in_the_seed():
    """Every number of PAPER as the seed states it (read from its text, not from the module)."""
    text = open(SEED_TEXT[0], encoding="utf-8").read()
    assert "overpressure coefficient is about 1.18" in text and A.PAPER["gamma_no_tube"].value == 1.18
    assert "overpressure coefficient is about 1.32" in text and A.PAPER["gamma_tube"].value == 1.32
    assert "$H_z = 80$ mm" in text and A.PAPER["max_static_band_height_m"].value == pytest.approx(0.080)
    assert "(e) $t=8$ s" in text and A.PAPER["discharge_time_no_tube_s"].value == 8.0    # last frame, Figs. 3-4
    assert "(f) $t = 11$ s" in text and A.PAPER["discharge_time_tube_s"].value == 11.0  # last frame, Figs. 5-6
    assert "(e) $t = 7$ s (f) $t = 11$ s" in text   # the frame interval that sets the tube's tolerance
    assert A.PAPER["discharge_time_tube_s"].band == 11.0 - 7.0
    assert "When $MFI > 0.3$, the flow state is the mass flow" in text and A.MFI_THRESHOLD == 0.3
    assert "flow rate of grains in the silo with a central decompression tube is lower" in text


def fake_case(tube, **kw):
    """A case with the keys the report reads (a flowing outlet, s = 2.5, no heap)."""
    c = dict(tube=tube, level="quick", state_id=f"id{int(tube)}", coarse_grain_factor=2.5,
             cpu_time_s=100.0, particle_steps=4.0e6, discharge_time_s=20.0, discharge_time_extrapolated=True,
             discharge_fraction=0.95, discharge_time_beverloo_seed_grains_s=10.0, overpressure_coefficient=1.0,
             mfi_mean=0.6, flow_regime="mass", band_centres_m=[0.04, 0.08, 0.13], band_of_max_static=0,
             settled_heap_angle_deg=-2.0, fill_mode="pour", max_static_wall_pressure_Pa=2000.0,
             outlet_state="flowing", discharged_clumps=120, longest_outflow_pause_s=0.02,
             recorded_discharge_s=0.6)
    c.update(kw)
    return c


def rows_by_headline(cases):
    s = A.summarize(cases)
    paper.check_rows(s.report, "test")
    by = {r["headline"]: r for r in s.report}
    assert len(by) == len(s.report)          # one stable headline key per row
    return s, by


def test_summary_picks_the_finest_level_then_the_finest_grains():
    cases = [fake_case(False, level="smoke", coarse_grain_factor=3.0, state_id="a"),
             fake_case(False, coarse_grain_factor=3.0, state_id="b"),
             fake_case(False, coarse_grain_factor=2.5, state_id="c"),
             fake_case(True, coarse_grain_factor=2.5, state_id="d"),
             fake_case(True, coarse_grain_factor=2.5, state_id="e")]      # equal factors: the later one
    s = A.summarize(cases)
    assert s.numbers["analysed_level"] == "quick"
    assert [c["state_id"] for c in s.numbers["cases"]] == ["c", "e"]
    assert s.numbers["clump_steps_per_s"] == pytest.approx(4.0e4)
    assert s.numbers["sphere_steps_per_s"] == pytest.approx(4 * 4.0e4)
    with pytest.raises(ValueError, match="no soybean_silo case"):
        A.summarize([])


def test_verdicts_at_the_tolerance_edges():
    """Each band as the policy states it: 8 +- 2 s and 11 +- 4 s (frame intervals of the
    seed's Figs. 3-6), gamma +- 8.2 % (2x the measured run-to-run change), the band of
    the static maximum H2 (80 +- 20 mm)."""
    _, by = rows_by_headline([fake_case(False, level="reference", discharge_time_beverloo_seed_grains_s=10.0,
                                        overpressure_coefficient=1.18 * 1.082, band_of_max_static=1),
                              fake_case(True, level="reference", discharge_time_beverloo_seed_grains_s=15.01,
                                        overpressure_coefficient=1.32 * (1 - 0.0821), flow_regime="funnel",
                                        mfi_mean=0.2)])
    assert by["discharge_time_beverloo_no_tube"]["verdict"] == paper.REPRODUCED          # 10.0 = 8 + 2
    assert by["discharge_time_beverloo_tube"]["verdict"] == paper.NOT_REPRODUCED         # 15.01 > 11 + 4
    assert by["discharge_time_no_tube"]["verdict"] == paper.NOT_REPRODUCED               # 20 s, coarse clumps
    assert by["gamma_no_tube"]["verdict"] == paper.REPRODUCED
    assert by["gamma_tube"]["verdict"] == paper.NOT_REPRODUCED
    assert by["max_static_band_no_tube"]["verdict"] == paper.REPRODUCED                  # H2 = 80 mm
    assert by["max_static_band_tube"]["verdict"] == paper.NOT_REPRODUCED                 # H1 = 40 mm
    assert by["flow_regime_no_tube"]["verdict"] == paper.REPRODUCED                      # mass
    assert by["flow_regime_tube"]["verdict"] == paper.REPRODUCED                         # funnel
    assert by["heap_angle_no_tube"]["verdict"] == paper.NOT_REPRODUCED                   # flat bed
    assert by["max_static_pressure_no_tube"]["verdict"] == paper.NO_PAPER_VALUE
    assert by["outlet_flow_tube"]["verdict"] == paper.REPRODUCED
    assert "wider than ±25 %" in by["discharge_time_tube"]["tolerance"]                 # the written reason
    assert by["gamma_no_tube"]["source"].startswith("seed 001")


@pytest.mark.parametrize("key, half_width", [
    ("discharge_time_no_tube_s", 2.0),        # frames of Figs. 3-4 every 2 s
    ("discharge_time_tube_s", 4.0),           # the last two frames of Figs. 5-6: 7 s and 11 s
    ("gamma_no_tube", 0.082 * 1.18),          # 2x the 4.1 % of the Verlet-distance row
    ("gamma_tube", 0.082 * 1.32),
    ("max_static_band_height_m", 0.02),       # half of band H2 (60-100 mm)
])
def test_paper_bands_are_the_stated_ones(key, half_width):
    v = A.PAPER[key]
    assert v.band == pytest.approx(half_width, rel=1e-12)
    for sign in (-1, 1):
        assert v.verdict(v.value + sign * 0.999 * half_width) == paper.REPRODUCED
        assert v.verdict(v.value + sign * 1.001 * half_width) == paper.NOT_REPRODUCED


def test_discharge_ratio_is_judged_against_the_seed_to_seed_spread():
    """The tube must slow the discharge by more than 2x the T95 difference of two seeds
    (7.8 %): a ratio of 1.15 is not resolved from noise, 1.2 is."""
    for ratio, verdict in ((1.15, paper.NOT_REPRODUCED), (1.2, paper.REPRODUCED)):
        _, by = rows_by_headline([fake_case(False, level="reference"),
                                  fake_case(True, level="reference", discharge_time_s=20.0 * ratio)])
        assert by["discharge_time_ratio"]["verdict"] == verdict, ratio
        assert by["discharge_time_ratio"]["ours"] == f"{ratio:.3g}"


def test_a_clogged_outlet_reproduces_no_discharge_number():
    _, by = rows_by_headline([fake_case(False, level="reference", outlet_state="clogged",
                                        longest_outflow_pause_s=0.4, discharge_time_beverloo_seed_grains_s=8.0,
                                        overpressure_coefficient=1.18),
                              fake_case(True, level="reference")])
    assert by["outlet_flow_no_tube"]["verdict"] == paper.NOT_REPRODUCED
    assert by["outlet_flow_no_tube"]["ours"].startswith("clogged: 120 clumps out")
    for k in ("discharge_time_beverloo_no_tube", "gamma_no_tube", "flow_regime_no_tube"):
        assert by[k]["verdict"] == paper.NOT_REPRODUCED and by[k]["verdict_if_flowing"] == paper.REPRODUCED, k
        assert "clogged" in by[k]["note"]
    assert by["max_static_band_no_tube"]["verdict"] == paper.NOT_REPRODUCED   # static state: not downgraded
    assert "verdict_if_flowing" not in by["max_static_band_no_tube"]


def test_a_tube_setting_not_run_is_reported_as_such():
    # at the reference level the tube is passable: a tube case not run is "not run", not reproduced
    _, by = rows_by_headline([fake_case(False, level="reference")])
    for k in ("discharge_time_tube", "gamma_tube", "flow_regime_tube"):
        assert by[k]["ours"] == "not run" and by[k]["verdict"] == paper.NOT_REPRODUCED
    assert "discharge_time_ratio" not in by
    _, by = rows_by_headline([fake_case(False, level="reference", mfi_mean=float("nan"), flow_regime="undetermined")])
    assert by["flow_regime_no_tube"]["verdict"] == paper.NOT_REPRODUCED
    # at the quick level the tube cannot pass the grains: its rows are not resolved, with the numbers why
    _, by = rows_by_headline([fake_case(False)])
    for k in ("discharge_time_tube", "gamma_tube", "flow_regime_tube"):
        assert by[k]["verdict"] == paper.NOT_RESOLVED
        assert "tube not passable at x2.5: bore 2.9 grain sizes, holes 1.4" in by[k]["not_resolved_why"]
    # ... and its 0.6 s discharge cannot give the developed discharge (the static rows stay judged)
    assert by["discharge_time_no_tube"]["verdict"] == paper.NOT_RESOLVED
    assert by["flow_regime_no_tube"]["verdict"] == paper.NOT_RESOLVED
    assert by["gamma_no_tube"]["verdict"] in (paper.REPRODUCED, paper.NOT_REPRODUCED)
    assert by["max_static_band_no_tube"]["verdict"] in (paper.REPRODUCED, paper.NOT_REPRODUCED)


# ---------------------------------------------------------------------------------------------
# the ring field, eq. 9 read four ways, the rest criterion
# ---------------------------------------------------------------------------------------------
GEOM = (0.24, 0.07, 45.0)


def test_ring_band_shares_split_a_ring_by_wall_area():
    rings = np.array([0.0, 0.01, 0.02, 0.085, 0.095, 0.105])
    bands = np.array([0.0, 0.015, 0.09, 0.105])
    sh = A.ring_band_shares(rings, bands, *GEOM)
    assert sh.shape == (5, 3)
    assert np.allclose(sh.sum(axis=1), 1.0)                       # the bands cover the rings
    assert sh[0].tolist() == [1.0, 0.0, 0.0]
    # ring 10-20 mm split at 15 mm by cone area: pi (r_a + r_b) * slant of each part (r = 35 mm + z)
    part = lambda za, zb: math.pi * (0.035 + za + 0.035 + zb) * math.hypot(zb - za, zb - za)
    assert sh[1, 0] == pytest.approx(part(0.01, 0.015) / part(0.01, 0.02), rel=1e-12)
    # ring 85-95 mm (cylinder) split at 90 mm: by height
    assert sh[3, 1] == pytest.approx(0.5, rel=1e-12) and sh[3, 2] == pytest.approx(0.5, rel=1e-12)
    # a uniform pressure on every ring gives that pressure in every band, split or not
    area = A.ring_band_shares(rings, rings, *GEOM)   # identity layout
    assert np.allclose(area, np.eye(5))
    from silolib.geometry.cylinder import wall_area_between
    ra = wall_area_between(rings[:-1], rings[1:], *GEOM)
    assert np.allclose(A.band_pressure_from_rings(1234.0 * ra, ra, sh), 1234.0, rtol=1e-12)
    # over time too: (n_times, n_rings) -> (n_times, n_bands)
    assert A.band_pressure_from_rings(np.vstack([ra, 2 * ra]), ra, sh).shape == (2, 3)
    for bad in ([0.0, 0.2], [0.05, 0.02], [-0.01, 0.05]):    # above the rings, decreasing, below the outlet
        with pytest.raises(ValueError, match="band_edges"):
            A.ring_band_shares(rings, bad, *GEOM)


def test_gamma_read_four_ways_known_answer():
    """P_ns = 1.0, 2.0, 1.5 and P_nd = 1.3, 2.2, 3.0 (kPa) over bands 20-60-100-160 mm: the
    static maximum is band 2 (60-100 mm, which holds 80 mm): γ there = 2.2 / 2.0 = 1.1; the
    old max/max = 3.0 / 2.0 = 1.5 (two different bands)."""
    g = A.gamma_readings([1.0, 2.0, 1.5], [1.3, 2.2, 3.0], [0.02, 0.06, 0.10, 0.16], smooth_s=0.05)
    assert g.band_of_static_max == 1 and g.band_at_80mm == 1
    assert g.gamma_at_static_max_band == pytest.approx(1.1)
    assert g.gamma_at_80mm == pytest.approx(1.1)
    assert g.gamma_max_over_max == pytest.approx(1.5)
    assert np.allclose(g.gamma_per_band, [1.3, 1.1, 2.0])
    # a layout without a band at 80 mm: NaN there, the others unchanged
    g2 = A.gamma_readings([1.0, 2.0], [1.3, 2.2], [0.10, 0.16, 0.24], smooth_s=0.0)
    assert math.isnan(g2.gamma_at_80mm) and g2.band_at_80mm == -1
    assert A.band_containing([0.02, 0.06, 0.10], 0.06) == 1 and A.band_containing([0.02, 0.06], 0.3) == -1


def test_static_maximum_height_uses_a_running_mean():
    e = np.arange(0.0, 0.13, 0.01)                 # 12 rings of 10 mm
    p = np.array([1, 1, 1, 2, 2, 2, 3, 3, 3, 1, 4.5, 1], float)   # one spiky ring at 100-110 mm
    assert A.static_maximum_height(e, p, 1) == pytest.approx(0.105)
    assert A.static_maximum_height(e, p, 3) == pytest.approx(0.075)     # the broad maximum
    with pytest.raises(ValueError, match="ring_pressure"):
        A.static_maximum_height(e, p[:-1])


def test_rest_window_needs_both_criteria_for_the_hold():
    t = np.arange(0, 1.0, 0.05)
    ke = np.where(t < 0.3, 1e-6, 1e-9)
    vm = np.where(t < 0.5, 0.05, 0.001)
    vm[12] = 0.05                                   # a grain kicked at 0.6 s: the window restarts
    onset, reached = A.rest_onset(t, ke, vm, 1e-8, 0.01, 0.2)
    assert onset == pytest.approx(0.65) and reached == pytest.approx(0.85)
    assert A.rest_onset(t, ke, vm, 1e-8, 0.01, 0.5) == (None, None)      # never 0.5 s without a break
    assert A.rest_onset(t, ke, vm, 1e-8, 0.01, 0.2, t_from=0.7)[0] == pytest.approx(0.7)
    for name, args in (("rest_ke_per_grain_J", (-1e-8, 0.01, 0.2)), ("rest_max_speed_m_s", (1e-8, 0.0, 0.2)),
                       ("rest_hold_s", (1e-8, 0.01, float("nan")))):
        with pytest.raises(ValueError, match=name):
            A.RestWindow(*args)


# ---------------------------------------------------------------------------------------------
# silo theory (Janssen, EN 1991-4) against hand-computed values
# ---------------------------------------------------------------------------------------------
R_SILO = 0.12
A_SILO, U_SILO = math.pi * R_SILO ** 2, 2 * math.pi * R_SILO


def test_lateral_pressure_ratio_en_and_jaky():
    # EN 1991-4 Table E.1, soybeans: phi_im = 25 deg, K_m = 0.63 = 1.1 (1 - sin 25 deg) = 1.1 x 0.577382
    assert A.lateral_pressure_ratio(25.0) == pytest.approx(0.635120, abs=1e-6)
    assert A.lateral_pressure_ratio(30.0, 1.0) == pytest.approx(0.5, rel=1e-12)
    for bad in (0.0, 90.0, float("nan")):
        with pytest.raises(ValueError, match="phi_deg"):
            A.lateral_pressure_ratio(bad)


def test_janssen_known_answer():
    """K = 0.5, mu = 0.32, R = 0.12 m: z_o = R / (2 K mu) = 0.375 m; gamma = 7000 N/m^3:
    p_ho = gamma K z_o = 1312.5 Pa; at z = z_o, Y_J = 1 - 1/e = 0.6321206:
    p_h = 829.66 Pa, p_w = 265.49 Pa, p_v = 1659.32 Pa."""
    j = A.janssen_pressures([0.0, 0.375, 10.0], 7000.0, A_SILO, U_SILO, 0.5, 0.32)
    assert j["z_o"] == pytest.approx(0.375, rel=1e-12)
    assert j["p_h"][1] == pytest.approx(829.66, abs=0.01)
    assert j["p_w"][1] == pytest.approx(265.49, abs=0.01)
    assert j["p_v"][1] == pytest.approx(1659.32, abs=0.01)
    assert j["p_h"][0] == 0.0
    assert j["p_h"][2] == pytest.approx(1312.5, rel=1e-9)            # deep: p_ho = gamma A / (mu U)
    # shallow: K gamma z (the hydrostatic limit)
    assert A.janssen_pressures(1e-4, 7000.0, A_SILO, U_SILO, 0.5, 0.32)["p_h"] == pytest.approx(0.35, rel=2e-4)
    assert A.hydrostatic_lateral_pressure(0.375, 7000.0, 0.5) == pytest.approx(1312.5)
    with pytest.raises(ValueError, match="mu"):
        A.janssen_pressures(0.1, 7000.0, A_SILO, U_SILO, 0.5, 0.0)


def test_en_intermediate_slenderness_known_answer():
    """Flat surface (h_o = 0): n = -1, Y_R = 1 - 1/(1 + z/z_o) and z_V = z_o ln(1 + z/z_o).
    At z = z_o = 0.375 m: Y_R = 0.5, p_h = 656.25 Pa; z_V = 0.375 ln 2 = 0.259930 m,
    p_v = 1819.51 Pa.  With h_o = 0.05 m: n = -(1 + 3 h_o / r)(1 - h_o / z_o) = -(2.25)(0.866667)
    = -1.95; at z = 0.3: Y_R = 1 - (0.25/0.325 + 1)^-1.95 = 1 - exp(-1.95 x 0.570545) = 0.671284."""
    e = A.en_intermediate_pressures([0.375], 7000.0, A_SILO, U_SILO, 0.5, 0.32, 0.0)
    assert e["n"] == pytest.approx(-1.0)
    assert e["p_h"][0] == pytest.approx(656.25, rel=1e-9)
    assert e["p_v"][0] == pytest.approx(7000.0 * 0.375 * math.log(2.0), rel=1e-9)
    e2 = A.en_intermediate_pressures([0.3, 0.04], 7000.0, A_SILO, U_SILO, 0.5, 0.32, 0.05)
    assert e2["n"] == pytest.approx(-1.95, rel=1e-9)
    assert e2["p_h"][0] == pytest.approx(1312.5 * (1 - (0.25 / 0.325 + 1) ** -1.95), rel=1e-12)
    assert e2["p_h"][0] / 1312.5 == pytest.approx(0.671284, abs=1e-6)
    assert e2["p_h"][1] == 0.0 and e2["p_v"][1] == pytest.approx(7000.0 * 0.04)    # above the wall contact
    # z_V is continuous at h_o and its n -> -1 limit matches the general expression nearby
    assert A.en_intermediate_pressures([0.05 + 1e-7], 7000.0, A_SILO, U_SILO, 0.5, 0.32, 0.05)["p_v"][0] == \
        pytest.approx(7000.0 * 0.05, rel=1e-5)
    with pytest.raises(ValueError, match="h_o"):
        A.en_intermediate_pressures([0.1], 7000.0, A_SILO, U_SILO, 0.5, 0.32, 0.5)


def test_en_hopper_filling_pressures_known_answers():
    """Shallow (the seed's 45 deg cone): beta = 45 deg, K = 0.5, mu_h = 0.32: tan beta = 1 >
    (1 - K)/(2 mu_h) = 0.78125, so shallow; mu_heff = (1 - K)/(2 tan beta) = 0.25, F = 1 - 0.2 /
    (1 + 1/0.25) = 0.96, n = 2 (0.8)(0.25)(1) = 0.4.  h_h = 0.12 m, gamma = 7000, p_vft = 1000 Pa,
    at x = 0.06 m (x/h_h = 0.5, 0.5^0.4 = 0.757858): p_v = 840 (0.5 - 0.757858)/(-0.6) + 757.858
    = 361.000 + 757.858 = 1118.858 Pa; p_n = 1074.104 Pa; p_t = 268.526 Pa.
    Steep: beta = 20 deg, K = 0.5, mu_h = 0.4: tan 20 = 0.363970 < 0.625; F = 1 - 0.2/(1 +
    0.363970/0.4) = 1 - 0.2/1.909925 = 0.895284; n = 1.6 (0.4)/0.363970 = 1.758386; h_h = 1,
    gamma = 10000, p_vft = 5000, x = 0.5: 0.5^n = exp(-1.218820) = 0.295579; p_v = 10000 (0.5 -
    0.295579)/0.758386 + 5000 (0.295579) = 2695.47 + 1477.90 = 4173.37 Pa."""
    h = A.hopper_filling_pressures([0.06, 0.12], 0.12, 7000.0, 45.0, 0.5, 0.32, 1000.0)
    assert not h.steep and h.mu_eff == pytest.approx(0.25) and h.F == pytest.approx(0.96) and h.n == pytest.approx(0.4)
    assert h.p_v[0] == pytest.approx(1118.858, abs=0.002)
    assert h.p_n[0] == pytest.approx(1074.104, abs=0.002)
    assert h.p_t[0] == pytest.approx(268.526, abs=0.002)
    assert h.p_v[1] == pytest.approx(1000.0, rel=1e-12)               # p_v = p_vft at the transition
    st = A.hopper_filling_pressures([0.5], 1.0, 10000.0, 20.0, 0.5, 0.4, 5000.0)
    assert st.steep and st.F == pytest.approx(0.895284, abs=1e-6) and st.n == pytest.approx(1.758386, abs=1e-6)
    assert st.p_v[0] == pytest.approx(4173.37, abs=0.02)
    assert st.p_t[0] == pytest.approx(0.4 * st.p_n[0], rel=1e-12)
    # n = 1 exactly: the limit -r ln r; continuous with n = 1 +- 1e-6
    h1 = A.hopper_filling_pressures([0.3], 1.0, 1000.0, 45.0, 0.5, 0.3, 100.0, b=0.2, S=1 / (0.8 * 0.25))
    assert h1.n == pytest.approx(1.0, rel=1e-12)
    pv1 = h1.p_v[0]
    assert pv1 == pytest.approx(1000.0 * (-0.3 * math.log(0.3)) + 100.0 * 0.3, rel=1e-9)
    for bad in (dict(beta_deg=90.0), dict(p_vft=-1.0), dict(b=1.0)):
        kw = dict(x=[0.1], apex_height=0.12, unit_weight=7000.0, beta_deg=45.0, K=0.5, mu_h=0.32, p_vft=1000.0)
        kw.update(bad)
        with pytest.raises(ValueError, match=next(iter(bad))):
            A.hopper_filling_pressures(**kw)
    with pytest.raises(ValueError, match="x"):
        A.hopper_filling_pressures([0.2], 0.12, 7000.0, 45.0, 0.5, 0.32, 1000.0)


def _uniform_bed(rho_b, top, n=60000, seed=3):
    """Grain centres uniform in the silo up to ``top`` (rejection sampling), each of the mass
    that makes the bulk density ``rho_b``."""
    from silolib.geometry.cylinder import point_in_silo, silo_volume_below
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-0.12, 0.12, (4 * n, 2)), rng.uniform(0, top, 4 * n)]
    pts = pts[point_in_silo(pts, 0.24, 0.52, 0.07, 45.0)][:n]
    vol = silo_volume_below(top, 0.24, 0.07, 45.0)
    return pts, np.full(len(pts), rho_b * vol / len(pts))


def test_bulk_density_surface_and_vertical_stress_of_a_synthetic_bed():
    x, m = _uniform_bed(700.0, 0.45)
    assert A.bulk_density_in_cylinder(x, m, 0.24, 0.12, 0.40) == pytest.approx(700.0, rel=0.02)
    M = m.sum()
    assert A.equivalent_surface_height(M, 700.0, *GEOM) == pytest.approx(0.45, rel=1e-9)
    assert A.equivalent_surface_height(0.5, 700.0, *GEOM) < 0.085             # a cone-only bed
    # no wall support: sigma_v = weight above / A; with 30 N carried by the rings above 0.2 m: less
    e = np.array([0.0, 0.085, 0.2, 0.3, 0.52])
    sv0 = A.mean_vertical_stress([0.2], x, m, e, np.zeros(4), 0.24, 9.81)[0]
    assert sv0 == pytest.approx(700.0 * 9.81 * 0.25, rel=0.02)
    sv1 = A.mean_vertical_stress([0.2], x, m, e, np.array([0.0, 0.0, 20.0, 10.0]), 0.24, 9.81)[0]
    assert sv0 - sv1 == pytest.approx(30.0 / A_SILO, rel=1e-9)
    with pytest.raises(ValueError, match="z_hi"):
        A.bulk_density_in_cylinder(x, m, 0.24, 0.3, 0.2)


def _theory_case(kind):
    """Ring forces of a synthetic bed whose static wall pressure is exactly Janssen (K_EN,
    mu_w = 0.32) on the cylinder and EN's hopper pressure on the cone ('janssen'), or
    K gamma z ('hydro'); its positions make rho_b = 700 kg/m^3 up to 0.45 m."""
    from silolib.geometry.cylinder import ring_edges as _re, wall_area_between
    e = _re(0.52, 0.085, 0.01)
    ra = wall_area_between(e[:-1], e[1:], *GEOM)
    x, m = _uniform_bed(700.0, 0.45)
    th = A.static_theory(ring_edges=e, ring_area=ra, ring_normal_force=np.ones(len(ra)),
                         ring_shear_force=np.zeros(len(ra)), positions=x, masses=m, band_edges=e,
                         diameter=0.24, outlet_diameter=0.07, hopper_angle_deg=45.0, grain_size=0.0175,
                         wall_friction=0.32, grain_friction=0.57)
    p = th.theory["janssen_K_EN" if kind == "janssen" else "k_hydrostatic_K_EN"]
    return e, ra, x, m, p * ra, th


def test_static_theory_recovers_a_janssen_bed_and_a_frictionless_one():
    for kind, pos in (("janssen", 0.0), ("hydro", 1.0)):
        e, ra, x, m, fn, _ = _theory_case(kind)
        th = A.static_theory(ring_edges=e, ring_area=ra, ring_normal_force=fn, ring_shear_force=0.32 * fn,
                             positions=x, masses=m, band_edges=[0.02, 0.06, 0.085, 0.16, 0.24, 0.32, 0.40],
                             diameter=0.24, outlet_diameter=0.07, hopper_angle_deg=45.0, grain_size=0.0175,
                             wall_friction=0.32, grain_friction=0.57)
        key = "janssen_K_EN" if kind == "janssen" else "k_hydrostatic_K_EN"
        assert np.allclose(th.ratio[key], 1.0, rtol=1e-9)
        cyl = ~np.isnan(th.position)
        assert cyl.tolist() == [False, False, True, True, True, True]
        assert np.allclose(th.position[cyl], pos, atol=1e-9)
        assert np.allclose(th.mu_mobilised, 0.32)
        inp = th.inputs
        assert inp["bulk_density_kg_m3"]["value"] == pytest.approx(700.0, rel=0.02)
        assert inp["equivalent_surface_m"]["value"] == pytest.approx(0.45, rel=0.01)
        assert inp["K_EN"]["value"] == pytest.approx(0.635120, abs=1e-6)
        assert inp["hopper_class"]["value"] == "shallow"
        assert all("source" in v for v in inp.values())
    # K = p_w / sigma_v from the force balance: a Janssen wall (tau = mu p) gives back K_EN
    # where the bed is deep enough for the weight above to be resolved (0.16-0.32 m)
    e, ra, x, m, fn, th0 = _theory_case("janssen")
    th = A.static_theory(ring_edges=e, ring_area=ra, ring_normal_force=fn, ring_shear_force=0.32 * fn, positions=x,
                         masses=m, band_edges=[0.16, 0.24, 0.32], diameter=0.24, outlet_diameter=0.07,
                         hopper_angle_deg=45.0, grain_size=0.0175, wall_friction=0.32, grain_friction=0.57)
    assert np.allclose(th.k_wall, 0.635, rtol=0.06)


def test_tube_contents_left_fraction_known_answer():
    init = np.array([[0.0, 0.0, 0.2], [0.01, 0.0, 0.3], [0.1, 0.0, 0.2], [0.0, 0.01, 0.4]])
    tube_rows = [0, 1, 3]                         # three clumps in the tube at the opening
    final = np.array([[0.0, 0.0, 0.15], [0.08, 0.0, 0.1], [0.1, 0.0, 0.1]])
    final_index = [0, 1, 2]                      # 0 still inside, 1 left through a hole, 3 discharged
    assert A.tube_contents_left_fraction(init, tube_rows, final, final_index, 0.025, 0.04, 0.52) == pytest.approx(2 / 3)
    assert math.isnan(A.tube_contents_left_fraction(init, [], final, final_index, 0.025, 0.04, 0.52))
    with pytest.raises(ValueError, match="final_index"):
        A.tube_contents_left_fraction(init, tube_rows, final, [0, 1], 0.025, 0.04, 0.52)


def test_bed_height_and_funnel_onset_known_answers():
    # 720 kg/m^3: one metre of cylinder holds 720 pi 0.12^2 = 32.57 kg; 2.6 kg out lowers a 0.45 m bed by 79.8 mm
    M = 720.0 * (0.0017648 + math.pi * 0.0144 * (0.45 - 0.085))
    assert A.bed_height_after(0.0, M, 720.0, *GEOM) == pytest.approx(0.45, rel=1e-3)
    assert A.bed_height_after(2.6, M, 720.0, *GEOM) == pytest.approx(0.45 - 2.6 / (720 * math.pi * 0.0144), rel=1e-3)
    ts = np.arange(0.0, 3.0, 0.05)
    mfi = np.where(ts < 1.5, 0.8, 0.1)
    # the 0.2 s mean over 5 snapshots: at 1.55 s one of 0.8 and four of 0.1 = 0.24 < 0.3 (at 1.5 s: 0.38)
    assert A.funnel_onset(ts, mfi, 0.0) == pytest.approx(1.55)
    assert math.isnan(A.funnel_onset(ts, np.full(len(ts), 0.8), 0.0))
    assert math.isnan(A.funnel_onset(ts, np.full(len(ts), 0.1), 0.0))   # never mass flow after the start-up


def test_a_bed_not_at_rest_leaves_its_static_headlines_unresolved():
    moving = dict(static_at_rest=False, ke_per_grain_at_opening_J=6e-6, max_grain_speed_at_opening_m_s=0.3,
                  timestep_safety=0.5)
    _, by = rows_by_headline([fake_case(False, level="reference", **moving)])
    for k in ("gamma_no_tube", "gamma_max_over_max_no_tube", "max_static_band_no_tube"):
        assert by[k]["verdict"] == paper.NOT_RESOLVED
        assert "not at rest at the opening (6e-06 J per clump, fastest 0.3 m/s)" in by[k]["not_resolved_why"]
    assert by["discharge_time_beverloo_no_tube"]["verdict"] != paper.NOT_RESOLVED   # the discharge rows stay
    assert "NOT at rest" in by["static_at_rest_no_tube"]["ours"]
    _, by = rows_by_headline([fake_case(False, level="reference", static_at_rest=True, settle_time_s=0.8,
                                        ke_per_grain_at_opening_J=1e-9, max_grain_speed_at_opening_m_s=0.005)])
    assert by["gamma_no_tube"]["verdict"] != paper.NOT_RESOLVED
    assert by["static_at_rest_no_tube"]["ours"].startswith("at rest: the criterion held 0.80 s after the fill")


def test_studies_build_from_their_runs(monkeypatch):
    """halfstep pairs runs of one physics at a step and half of it and reports each
    headline's relative change against the 5 % bar; tube lists the tube runs' headlines."""
    from types import SimpleNamespace as NS
    base = dict(tube=False, seed=1, coarse_grain_factor=2.0)
    recs = [NS(params=dict(base, timestep_fraction=0.25, timestep_safety=0.25), state_id="f"),
            NS(params=dict(base, timestep_fraction=0.125, timestep_safety=0.125), state_id="h"),
            NS(params=dict(base, tube=True, timestep_fraction=0.25, timestep_safety=0.25), state_id="t")]
    cases = {"f": dict(gamma_at_static_max_band=1.20, max_static_wall_pressure_Pa=2000.0, cpu_time_s=10.0),
             "h": dict(gamma_at_static_max_band=1.26, max_static_wall_pressure_Pa=2040.0, cpu_time_s=20.0),
             "t": dict(tube_contents_left_fraction=0.8, tube_bore_over_grain=7.14, tube_hole_over_grain=3.57,
                       tubular_filling=True, coarse_grain_factor=2.0, cpu_time_s=5.0)}

    def fake(rec):
        return dict(cases[rec.state_id], tube=rec.params["tube"], seed=1, state_id=rec.state_id)
    monkeypatch.setattr(A, "analyze_run", fake)
    hs = A.build_halfstep(recs)
    (pair,) = hs["pairs"]                     # the tube run has no half-step partner
    assert pair["state_ids"] == ["f", "h"]
    assert pair["relative_change"]["gamma_at_static_max_band"] == pytest.approx(0.05)
    assert pair["relative_change"]["max_static_wall_pressure_Pa"] == pytest.approx(0.02)
    assert pair["within_tolerance"]["max_static_wall_pressure_Pa"] is True
    assert pair["within_tolerance"]["discharge_time_s"] is None          # not in these runs
    assert hs["cpu_time_s"] == pytest.approx(30.0)
    (row,) = A.halfstep_report_rows(dict(hs, source="test"))
    assert "gamma_at_static_max_band +5.0 %" in row["ours"]
    tb = A.build_tube(recs)
    assert [r["state_id"] for r in tb["runs"]] == ["t"]
    (trow,) = A.tube_report_rows(dict(tb, source="test"))
    assert trow["verdict"] == paper.REPRODUCED and "filled through the tube" in trow["quantity"]
    with pytest.raises(ValueError, match="no pair"):
        A.build_halfstep(recs[:1])


def test_seeds_merge_into_one_case_and_widen_the_verdict():
    a = fake_case(False, level="reference", seed=1, state_id="s1", physics_id="P", gamma_at_static_max_band=1.05,
                  overpressure_coefficient=1.05)
    b = fake_case(False, level="reference", seed=2, state_id="s2", physics_id="P", gamma_at_static_max_band=1.13,
                  overpressure_coefficient=1.13)
    level, cases = A.base_cases([a, b])
    (c,) = cases
    assert c["seeds"] == [1, 2] and c["seed_state_ids"] == ["s1", "s2"]
    assert c["gamma_at_static_max_band"] == pytest.approx(1.09)
    assert c["seed_half_range"]["gamma_at_static_max_band"] == pytest.approx(0.04)
    assert c["cpu_time_s"] == pytest.approx(200.0)                      # both seeds' cost
    # 1.09 is 0.09 below 1.18, outside its +-0.0968 band? no: inside; push it out by 0.02:
    # mean 1.0732 is 0.1068 below 1.18 (> 0.0968) but within the band + half the range (0.0968 + 0.04)
    a2, b2 = dict(a, gamma_at_static_max_band=1.0332), dict(b, gamma_at_static_max_band=1.1132)
    _, by = rows_by_headline([a2, b2])
    assert by["gamma_no_tube"]["verdict"] == paper.REPRODUCED and "seeds' range" in by["gamma_no_tube"]["note"]
    assert "seeds 1, 2: 1.03, 1.11" in by["gamma_no_tube"]["ours"]
    a3, b3 = dict(a, gamma_at_static_max_band=0.90), dict(b, gamma_at_static_max_band=0.92)
    _, by = rows_by_headline([a3, b3])
    assert by["gamma_no_tube"]["verdict"] == paper.NOT_REPRODUCED


# ---------------------------------------------------------------------------------------------
# real smoke runs
# ---------------------------------------------------------------------------------------------
def smoke_run(out, *sets):
    cmd = ["/usr/bin/python3", os.path.join(REPO, "yade_scripts", "yade_noserver"),
           "-n", "-x", os.path.join(REPO, "yade_scripts", "soybean_silo.py"), "--level", "smoke",
           "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    (path,) = glob.glob(os.path.join(str(out), "soybean_silo", "runs", "*.h5"))
    return io.read_run(path, scenario="soybean_silo")


@pytest.mark.parametrize("sets, name, numbers", [
    (["pressure_ring_height_m=0"], "pressure_ring_height_m", ()),                  # ring height <= 0
    (["pressure_ring_height_m=-0.01"], "pressure_ring_height_m", ()),
    (["grain_mass_kg=13.7", "pressure_ring_top_m=0.45"], "pressure_ring_top_m", ("0.45", "0.4666")),   # bed not covered
    (["pressure_band_edges_mm=20,60,600"], "pressure_band_edges_mm", ("0.600",)),  # a band edge outside the silo
    (["tube=True", "tube_diameter_m=0.03"], "tube_diameter_m", ("0.03", "0.042")),  # bore < 2 grain sizes: both numbers
    (["rest_ke_per_grain_J=-1e-8"], "rest_ke_per_grain_J", ()),                    # a criterion that can never hold
    (["rest_max_speed_m_s=0"], "rest_max_speed_m_s", ()),
])
def test_bad_input_through_the_scene_entry_point(tmp_path, sets, name, numbers):
    """One ``error:`` line naming the parameter, exit status 2, nothing written."""
    cmd = ["/usr/bin/python3", os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(REPO, "yade_scripts", "soybean_silo.py"), "--level", "smoke", "--out", str(tmp_path / "out")]
    for x in sets:
        cmd += ["--set", x]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr[-1500:]
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and name in errors[0], r.stderr[-1500:]
    for n in numbers:
        assert n in errors[0]
    assert not (tmp_path / "out").exists()


def test_smoke_run_and_analyze(tmp_path):
    rec = smoke_run(tmp_path, "tube=True")
    p = params_for_level("soybean_silo", "smoke", {"tube": "True"})
    a = rec.attrs
    assert rec.completed and rec.params["tube"] is True
    assert rec.series("wall_pressure").shape[1] == 6
    assert len(rec.fields["slice_time"].data) >= 3
    # --- independent expectation 1: the grain balance closes EXACTLY against the number of
    # clumps the parameter set asks for (its mass over the template clump's mass, computed
    # here without YADE), and every exit record is one clump
    template = soybean_clump(*p.clump_dims_m)
    expected = int(round(p.sector_fraction * p.grain_mass_kg / template.mass(p.density_kg_m3)))
    bal = a["grain_balance"]
    assert bal["created"] == a["n_clumps"] == len(rec.fields["initial_positions"].data) == expected
    assert bal["discharged"] == len(rec.fields["exit_time"].data) == len(rec.fields["exit_mass"].data) > 0
    assert bal["removed"] == 0 and bal["left_uncounted"] == 0            # nothing trimmed, nothing unseen
    assert bal["in_scene"] + bal["discharged"] == expected and bal["ok"]
    # --- independent expectation 2: YADE's clump masses (appendClumped, discretization=15)
    # against density x the union volume of the four member spheres by a 120^3 grid
    # integration (no Monte Carlo, no YADE; within 0.3 % of the exact union, test above).
    # YADE integrates each clump on a grid aligned with the axes, so the mass depends on the
    # clump's orientation: measured -0.4 to +1.3 % per clump, +0.24 % on the bed's mean.
    # Tolerances: 2 % per clump, 1 % for the mean over the bed (poured and all above the outlet).
    m_grid = p.density_kg_m3 * grid_union(template.relative_positions, template.radii, n=120)[0]
    assert rec.fields["exit_mass"].data == pytest.approx(np.full(bal["discharged"], m_grid), rel=0.02)
    assert a["clump_mass_kg"] == pytest.approx(m_grid, rel=0.02)
    assert a["bed_mass_kg"] / expected == pytest.approx(m_grid, rel=0.01)
    # the smoke run poured its clumps through the inlet, all of them, and settled them
    assert a["fill_mode"] == "pour" and a["fill_complete"]
    assert [ph["name"] for ph in a["phases"]][:2] == ["fill", "settle"]
    assert a["poured_mass_kg"] == pytest.approx(a["bed_mass_kg"], rel=1e-9)
    assert a["poured_mass_kg"] == pytest.approx(rec.params["grain_mass_kg"], rel=0.02)
    assert 0.5 * rec.params["pour_mass_rate_kg_s"] < a["pour_rate_achieved_kg_s"] <= 1.05 * rec.params["pour_mass_rate_kg_s"]
    poured = rec.series("poured_mass")
    assert poured[0] < poured[-1] == pytest.approx(a["poured_mass_kg"])
    # --- the pipeline: analyze_run -> summarize -> figures -> summary.json
    s = pipeline.analyze_scenario(str(tmp_path), "soybean_silo")
    assert s["analysed_level"] == "smoke" and len(s["cases"]) == 1
    c = s["cases"][0]
    assert c["tube"] is True and c["state_id"] == rec.state_id
    assert scenario.headline_numbers(A, c)["max_static_wall_pressure_Pa"] > 0
    assert c["discharged_mass_kg"] == pytest.approx(float(np.sum(rec.fields["exit_mass"].data)), rel=1e-12)
    assert c["discharged_clumps"] == bal["discharged"]
    assert c["fill_mode"] == "pour" and c["fill_time_s"] > 0
    assert not any(k.startswith("_") for k in c)                          # one flat dict
    assert [h["key"] for h in s["headlines"]] == [h.key for h in A.HEADLINES]
    heads = {r["headline"] for r in s["report"]}
    assert {"gamma_tube", "discharge_time_tube", "flow_regime_no_tube"} <= heads   # the missing case: "not run"
    for k in ("gamma_per_band", "gamma_at_static_max_band", "gamma_at_80mm", "gamma_max_over_max", "static_at_rest",
              "settle_time_s", "janssen_ratio_per_band", "tube_contents_left_fraction", "discharged_mass_kg",
              "discharge_time_extrapolated", "seeds"):
        assert k in c, k
    assert c["seeds"] == [p.seed]
    assert 0.0 <= c["tube_contents_left_fraction"] <= 1.0 or c["tube_contents_at_opening"] == 0
    by = {r["headline"]: r for r in s["report"]}
    assert by["gamma_tube"]["verdict"] == paper.NOT_RESOLVED        # the smoke tube (bore 2.4 d) is not passable
    for f in s["figures"]:
        assert os.path.exists(os.path.join(str(tmp_path), f))
    assert "soybean_silo/figures/wall_pressure_bands.png" in s["figures"]
    assert json.load(open(tmp_path / "soybean_silo" / "summary.json"))["cases"][0]["tube"] is True


def test_smoke_run_without_tube_comes_to_rest_and_balances_its_weight(tmp_path):
    """The no-tube smoke bed (168 clumps in the cone): the settle ends on the rest
    criterion; at rest, the grains' weight is carried by the closed lid and the wall rings
    (independent expectation: the vertical force balance W = F_lid + Σ_rings (F_n n_z +
    F_s u_z), from the recorded ring forces and the cone's geometry, within 3 %); the
    Hertz-Mindlin pairs carry the seed's frictions; the band pressures are sums of rings."""
    rec = smoke_run(tmp_path, "tube=False")
    a, f, p = rec.attrs, rec.fields, rec.params
    assert a["settle_reason"] == "condition" and a["static_at_rest_start"]
    assert 0 < a["settle_time_s"] < LEVELS["smoke"]["run"]["settle_time_s"]
    assert a["wall_pair_friction_tan"] == [pytest.approx(0.32)] and a["grain_pair_friction_tan"] == [pytest.approx(0.57)]
    t = rec.time
    st = [ph for ph in a["phases"] if ph["name"] == "static"][0]
    sel = (t >= st["t_start_s"]) & (t <= st["t_end_s"])
    fn = rec.series("wall_ring_normal_force")[sel].mean(axis=0)
    fs = rec.series("wall_ring_shear_force")[sel].mean(axis=0)
    lid = rec.series("outlet_lid_force")[sel].mean()
    e = f["ring_edges"].data
    cone = 0.5 * (e[:-1] + e[1:]) < 0.085
    c45 = math.cos(math.radians(45.0))            # the cone's inward normal and up-slope vector: n_z = u_z = cos 45
    wall_up = c45 * (fn[cone].sum() + fs[cone].sum())          # the cylinder's normals are horizontal
    weight = GRAVITY * a["bed_mass_kg"]
    assert lid + wall_up == pytest.approx(weight, rel=0.03)
    assert lid > 0 and fn[~cone].sum() == pytest.approx(0.0, abs=1e-9)            # the bed is in the cone
    # the band series is the rings summed (the rings' areas add up to the bands')
    ra = f["ring_area"].data
    sh = A.ring_band_shares(e, f["band_edges"].data, 0.24, 0.07, 45.0)
    assert np.allclose(ra @ sh, f["band_area"].data, rtol=1e-9)
    assert np.allclose(A.band_pressure_from_rings(rec.series("wall_ring_normal_force"), ra, sh),
                       rec.series("wall_pressure"), rtol=1e-9, atol=1e-9)
    assert len(f["ring_sample_time"].data) > 10 and f["ring_normal_force_samples"].data.shape[1] == len(ra)
    c = A.analyze_run(rec)
    assert c["static_at_rest"] is True and c["settle_time_s"] == pytest.approx(a["settle_time_s"])
    assert c["max_grain_speed_at_opening_m_s"] < p["rest_max_speed_m_s"]
    assert set(c["gamma_smoothing"]) == {"0", "0.01", "0.02", "0.05"}
    assert c["gamma_at_static_max_band"] == pytest.approx(c["gamma_per_band"][c["band_of_max_static"]])
    assert c["janssen_ratio_per_band"] is None                   # the smoke bed does not fill the cylinder


def test_quarter_sector_smoke_run_stays_in_its_sector(tmp_path):
    """A quarter of the silo between mirror planes: the clumps stay in the sector, the
    pressure bands are a quarter of the wall, the analysis reports whole-silo masses."""
    rec = smoke_run(tmp_path, "sector_deg=90", "grain_mass_kg=3.2")
    a = rec.attrs
    assert a["sector_deg"] == 90.0 and a["grain_balance"]["ok"]
    x = rec.fields["initial_positions"].data
    assert np.all(x[:, 0] > 0) and np.all(x[:, 1] > 0)          # the clumps' centres are in the quadrant
    # 3.2 kg in the whole silo: 0.8 kg (168 clumps at s = 3) in the quarter
    assert a["bed_mass_kg"] == pytest.approx(0.8, rel=0.03)
    # band areas: a quarter of the 48-gon's (cylinder band 160-240 mm: perimeter x height)
    R = 0.12
    perimeter_48 = 48 * 2 * R * math.sin(math.pi / 48)
    assert rec.fields["band_area"].data[3] == pytest.approx(0.25 * perimeter_48 * 0.08, rel=1e-9)
    c = A.analyze_run(rec)
    assert c["sector_deg"] == 90.0
    assert c["bed_mass_kg"] == pytest.approx(4 * a["bed_mass_kg"], rel=1e-12)
    assert c["discharged_mass_kg"] == pytest.approx(4 * float(np.sum(rec.fields["exit_mass"].data)), rel=1e-9)
    assert c["flow_rate_kg_per_s"] == pytest.approx(4 * A.discharge_time(
        *discharge.cumulative_discharge(rec.fields["exit_time"].data, rec.fields["exit_mass"].data,
                                        a["outlet_open_time_s"]), a["bed_mass_kg"]).flow_rate_kg_per_s, rel=1e-12,
                                                           nan_ok=True)   # NaN when the quarter's outlet clogs
    cv = A.curves(rec)
    assert cv["md"][-1] == pytest.approx(c["discharged_mass_kg"], rel=1e-12)   # figures: whole-silo masses too
    # the pour rate is reported for the whole silo
    assert 0.5 * rec.params["pour_mass_rate_kg_s"] < a["pour_rate_achieved_kg_s"] <= 1.05 * rec.params["pour_mass_rate_kg_s"]
