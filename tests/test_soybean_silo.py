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
    for f in s["figures"]:
        assert os.path.exists(os.path.join(str(tmp_path), f))
    assert "soybean_silo/figures/wall_pressure_bands.png" in s["figures"]
    assert json.load(open(tmp_path / "soybean_silo" / "summary.json"))["cases"][0]["tube"] is True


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
                                        a["outlet_open_time_s"]), a["bed_mass_kg"]).flow_rate_kg_per_s, rel=1e-12)
    cv = A.curves(rec)
    assert cv["md"][-1] == pytest.approx(c["discharged_mass_kg"], rel=1e-12)   # figures: whole-silo masses too
    # the pour rate is reported for the whole silo
    assert 0.5 * rec.params["pour_mass_rate_kg_s"] < a["pour_rate_achieved_kg_s"] <= 1.05 * rec.params["pour_mass_rate_kg_s"]
