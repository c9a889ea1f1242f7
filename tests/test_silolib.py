"""silolib without YADE: parameters, tables, geometry, particles, materials."""
import dataclasses
import math

import numpy as np
import pytest

from silolib import materials, particles
from silolib.geometry import Mesh, paneled_box, slot_silo
from silolib.params import RunSettings, params_for_level, scenario_params
from silolib.params.pea_silo import PeaSiloParams
from silolib.tables import batch_row_from_env, read_table, table_row


# ---- parameters -----------------------------------------------------------------------
def test_defaults_valid_and_state_id_stable():
    a, b = PeaSiloParams(), PeaSiloParams()
    assert a.state_id == b.state_id and len(a.state_id) == 16
    assert PeaSiloParams(seed=2).state_id != a.state_id


def test_parameter_added_later_keeps_old_state_ids():
    """A parameter declared with a legacy_value is left out of state_id at that value (the
    runs stored before it existed keep their id) and enters it otherwise, also when the
    default is another value."""
    from dataclasses import dataclass

    from silolib.params.base import ScenarioParams, param

    @dataclass(frozen=True)
    class Old(ScenarioParams):
        scenario = "toy"
        a: float = param(1.0, "m", "a length", gt=0)

    @dataclass(frozen=True)
    class New(ScenarioParams):
        scenario = "toy"
        a: float = param(1.0, "m", "a length", gt=0)
        b: float = param(360.0, "deg", "added later", choices=(90.0, 360.0), legacy_value=360.0)

    @dataclass(frozen=True)
    class Newer(ScenarioParams):     # the default changed later: the old physics keeps its id
        scenario = "toy"
        a: float = param(1.0, "m", "a length", gt=0)
        b: float = param(90.0, "deg", "added later", choices=(90.0, 360.0), legacy_value=360.0)

    assert New().state_id == Old().state_id
    assert Newer(b=360.0).state_id == Old().state_id and Newer().state_id != Old().state_id
    assert New(a=2.0).state_id == Old(a=2.0).state_id
    assert New(b=90.0).state_id != Old().state_id
    with pytest.raises(ValueError, match="b: must be one of"):
        New(b=45.0)


def test_state_id_ignores_run_settings(monkeypatch):
    """The identity is that of the physics values alone: the same physics reached through
    another level has the same state_id (the level name is not hashed), the level's run
    settings (durations, record period) do not enter it, and one physics value does."""
    _, levels = scenario_params("pea_silo")
    smoke = params_for_level("pea_silo", "smoke")
    assert "level" not in PeaSiloParams.field_names()
    # the smoke physics reached from the quick level (a table row setting every field)
    row = {k: str(v) for k, v in smoke.as_dict().items()}
    via_quick = params_for_level("pea_silo", "quick", row)
    assert via_quick.as_dict() == smoke.as_dict()
    assert via_quick.state_id == smoke.state_id
    assert params_for_level("pea_silo", "quick").state_id != smoke.state_id     # quick's own physics differs
    # every run setting of the level changed, and a record period given: the id stays
    run = levels["smoke"]["run"]
    changed = {k: (10 * v if isinstance(v, (int, float)) and not isinstance(v, bool) else v) for k, v in run.items()}
    changed["record_period_s"] = 0.5
    assert run and all(changed[k] != v for k, v in run.items())
    monkeypatch.setitem(levels["smoke"], "run", changed)
    assert params_for_level("pea_silo", "smoke").state_id == smoke.state_id
    # ... while one physics value changes it
    monkeypatch.setitem(levels["smoke"], "params", dict(levels["smoke"]["params"], seed=smoke.seed + 1))
    assert params_for_level("pea_silo", "smoke").state_id != smoke.state_id
    # the run's settings are a separate object sharing no field with the physics
    assert not {f.name for f in dataclasses.fields(RunSettings)} & set(PeaSiloParams.field_names())


@pytest.mark.parametrize("kwargs, field", [
    (dict(outlet_width_m=0.08), "outlet_width_m"),          # outlet wider than the silo
    (dict(grain_diameter_m=-0.007), "grain_diameter_m"),    # negative size
    (dict(grain_diameter_m=float("nan")), "grain_diameter_m"),
    (dict(silo_depth_m=float("inf")), "silo_depth_m"),
    (dict(friction_grain=-0.1), "friction_grain"),
    (dict(restitution_wall=0.0), "restitution_wall"),
    (dict(restitution_grain=1.2), "restitution_grain"),
    (dict(bed_height_m=0.5), "bed_height_m"),               # more grains than fit
    (dict(capillary_model="Willet"), "capillary_model"),    # misspelt model: refused, not zero force
    (dict(seed=1.5), "seed"),
    (dict(silo_depth_m=0.005), "silo_depth_m"),             # thinner than a grain
])
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PeaSiloParams(**kwargs)


def test_from_table_row_refuses_unknown_keys_and_lists_valid():
    with pytest.raises(ValueError) as e:
        PeaSiloParams.from_table_row({"outlet_widht_m": "0.04"})
    msg = str(e.value)
    assert "outlet_widht_m" in msg and "did you mean 'outlet_width_m'" in msg and "bed_height_m" in msg


def test_from_table_row_converts_strings():
    p = PeaSiloParams.from_table_row({"seed": "3", "cohesion_over_cmax": "0.25"})
    assert p.seed == 3 and p.cohesion_over_cmax == 0.25


def test_unknown_scenario_and_level():
    with pytest.raises(ValueError, match="scenario"):
        scenario_params("pea_sillo")
    with pytest.raises(ValueError, match="level"):
        params_for_level("pea_silo", "medium")
    with pytest.raises(ValueError, match="level"):
        RunSettings(level="fast")


def test_pea_cross_section_matches_mesh_volume():
    p = PeaSiloParams()
    m = slot_silo(p.silo_width_m, p.silo_depth_m, p.silo_height_m, p.outlet_width_m,
                  hopper_angle_deg=p.hopper_angle_deg, with_top=True)
    assert m.enclosed_volume() == pytest.approx(p.bed_cross_section_m2(p.silo_height_m) * p.silo_depth_m, rel=1e-9)
    assert p.hopper_angle_deg == pytest.approx(math.degrees(math.atan(0.1 / 0.01525)), rel=1e-9)


# ---- tables -------------------------------------------------------------------------------
def test_table_parsing(tmp_path):
    t = tmp_path / "x.table"
    t.write_text("# comment\nseed cohesion_over_cmax description level !OMP\n1 0.1 a smoke 1\n= 0.25 b = 1\n")
    header, rows, lines = read_table(str(t))
    assert header[0] == "seed" and rows[1]["seed"] == "1" and rows[1]["level"] == "smoke"
    params, run = table_row(str(t), lines[1])
    assert params == {"seed": "1", "cohesion_over_cmax": "0.25"} and run == {"description": "b", "level": "smoke"}
    assert batch_row_from_env(f"{t}:3") == (str(t), 3)


@pytest.mark.parametrize("text, msg", [("", "empty"), ("a b\n1\n", "2 columns"), ("a a\n1 2\n", "duplicate"),
                                       ("a\n=\n", "first row")])
def test_bad_tables(tmp_path, text, msg):
    t = tmp_path / "bad.table"
    t.write_text(text)
    with pytest.raises(ValueError, match=msg):
        read_table(str(t))


# ---- geometry -----------------------------------------------------------------------------
def _normals_point_inside(mesh, inside):
    c = mesh.centroids() + 1e-6 * mesh.normals()
    return np.all(inside(c))


@pytest.mark.parametrize("angle, n_out", [(0.0, 1), (45.0, 1), (45.0, 2), (0.0, 2)])
def test_slot_silo_volume_outlets_segments(angle, n_out):
    W, D, H, d = 0.4, 0.0075, 1.3, 0.08 / n_out
    m = slot_silo(W, D, H, d, hopper_angle_deg=angle, n_outlets=n_out, n_bottom_segments=10, with_top=True)
    cell = W / n_out
    hh = 0.5 * (cell - d) * math.tan(math.radians(angle))
    removed = n_out * 2 * 0.5 * (0.5 * (cell - d)) * hh
    assert m.enclosed_volume() == pytest.approx((W * H - removed) * D, rel=1e-9)
    assert m.area("outlet_lid") == pytest.approx(n_out * d * D, rel=1e-12)
    for j in range(n_out):
        assert m.area(f"outlet_lid_{j}") == pytest.approx(d * D)
    # bottom segments partition the bottom; each lies in its x interval
    seg = [g for g in m.groups if g.startswith("bottom_segment_")]
    allseg = np.concatenate([m.groups[g] for g in seg])
    assert sorted(allseg) == sorted(m.groups["bottom"])
    for g in seg:
        k = int(g.rsplit("_", 1)[1])
        x = m.centroids()[m.groups[g], 0]
        assert np.all((x >= k * W / 10 - 1e-12) & (x <= (k + 1) * W / 10 + 1e-12))


def test_slot_silo_normals_point_inwards():
    W, D, H = 0.073, 0.03, 0.399
    m = slot_silo(W, D, H, 0.0425, hopper_angle_deg=80.0)

    def inside(p):
        return (p[:, 0] > 0) & (p[:, 0] < W) & (p[:, 1] > 0) & (p[:, 1] < D) & (p[:, 2] > 0) & (p[:, 2] < H)
    assert _normals_point_inside(m, inside)


def test_slot_silo_bad_input():
    with pytest.raises(ValueError, match="outlet_width"):
        slot_silo(0.4, 0.01, 1.3, 0.5)
    with pytest.raises(ValueError, match="hopper_angle_deg"):
        slot_silo(0.4, 0.01, 1.3, 0.08, hopper_angle_deg=90.0)
    with pytest.raises(ValueError, match="width"):
        slot_silo(-0.4, 0.01, 1.3, 0.08)


def test_paneled_box_panels_orifice_normals():
    W, H, D0 = 0.1, 0.5, 0.03
    m = paneled_box(W, H, D0, panels_per_wall=2, n_orifice_segments=64, with_top=True)
    assert m.enclosed_volume() == pytest.approx(W * W * H, rel=1e-12)
    panels = [g for g in m.groups if g.startswith("panel_")]
    assert len(panels) == 8
    for g in panels:
        assert m.area(g) == pytest.approx(W * H / 2, rel=1e-12)
    n = 64
    assert m.area("outlet_lid") == pytest.approx(0.5 * n * (D0 / 2) ** 2 * math.sin(2 * math.pi / n), rel=1e-9)
    assert m.area("bottom") + m.area("outlet_lid") == pytest.approx(W * W, rel=1e-12)
    h = W / 2

    def inside(p):
        return (np.abs(p[:, 0]) < h) & (np.abs(p[:, 1]) < h) & (p[:, 2] > 0) & (p[:, 2] < H)
    assert _normals_point_inside(m, inside)
    with pytest.raises(ValueError, match="orifice_diameter"):
        paneled_box(0.1, 0.5, 0.1)


def test_mesh_subset_and_index_check():
    m = slot_silo(0.073, 0.03, 0.4, 0.04)
    sub = m.subset(["outlet_lid"])
    assert sub.area() == pytest.approx(m.area("outlet_lid"))
    with pytest.raises(ValueError, match="faces"):
        Mesh(np.zeros((3, 3)), [[0, 1, 5]])


# ---- particles ------------------------------------------------------------------------------
def test_truncated_gaussian_is_seeded_and_truncated():
    a = particles.truncated_gaussian_diameters(4.65e-3, 0.1, 20000, seed=3)
    b = particles.truncated_gaussian_diameters(4.65e-3, 0.1, 20000, seed=3)
    assert np.array_equal(a, b)
    assert np.all(np.abs(a / 4.65e-3 - 1) <= 0.2 + 1e-12)
    assert a.mean() == pytest.approx(4.65e-3, rel=3e-3)
    # a 2-sigma truncated normal has std 0.8796 sigma
    assert a.std() / 4.65e-3 == pytest.approx(0.1 * 0.8796, rel=0.03)


def test_bidisperse_counts():
    d = particles.bidisperse_diameters(0.006, 3500, 0.0075, 4000, seed=1)
    assert (d == 0.006).sum() == 3500 and (d == 0.0075).sum() == 4000



def test_check_no_overlap_names_the_worst_pair():
    c = [(0, 0, 0), (0.0019, 0, 0), (0.01, 0, 0), (0.0125, 0, 0)]
    with pytest.raises(ValueError, match=r"centres: 1 pairs .* grains 0 and 1 .* by 0\.1 of the smaller radius"):
        particles.check_no_overlap(c, [0.001, 0.001, 0.001, 0.001])
    particles.check_no_overlap(c[2:], [0.001, 0.001])          # touching at a gap: fine
    particles.check_no_overlap([(0, 0, 0), (0.002, 0, 0)], [0.001, 0.001])   # exactly touching: fine
    particles.check_no_overlap([(0, 0, 0)], [0.001])


def test_loose_lattice_with_max_diameter_never_overlaps():
    from scipy.spatial import cKDTree
    d = 0.006
    for jitter in (0.0, 0.5, 0.99):
        pts = particles.loose_lattice((0, 0, 0), (0.12, 0.06, 10.0), 1.02 * d, 2000, seed=3, jitter=jitter,
                                      max_diameter=d)
        dist, _ = cKDTree(pts).query(pts, k=2)
        assert dist[:, 1].min() >= d * (1 - 1e-12)
    # the old amplitude (a fraction of the spacing) at this spacing does overlap: the reason for max_diameter
    pts = particles.loose_lattice((0, 0, 0), (0.12, 0.06, 10.0), 1.02 * d, 2000, seed=3, jitter=0.05)
    dist, _ = cKDTree(pts).query(pts, k=2)
    assert dist[:, 1].min() < 0.95 * d
    with pytest.raises(ValueError, match="max_diameter"):
        particles.loose_lattice((0, 0, 0), (1, 1, 1), 0.01, 10, seed=1, max_diameter=0.011)
    with pytest.raises(ValueError, match="jitter"):
        particles.loose_lattice((0, 0, 0), (1, 1, 1), 0.01, 10, seed=1, jitter=1.0, max_diameter=0.01)


def test_loose_lattice_more_grains_than_fit():
    p = particles.loose_lattice((0, 0, 0), (0.1, 0.1, 0.1), 0.01, 1000, seed=1)
    assert p.shape == (1000, 3)
    assert np.all(np.diff(p[:, 2].round(6)) >= -0.01)  # filled from the bottom
    with pytest.raises(ValueError, match="do not fit"):
        particles.loose_lattice((0, 0, 0), (0.1, 0.1, 0.1), 0.01, 1001, seed=1)


def test_union_volume_of_separate_spheres_is_sum():
    r = 0.001
    v, com, inertia = particles.union_volume_and_inertia([[0, 0, 0], [0.01, 0, 0]], [r, r], n_samples=400_000)
    # spheres far apart: volume 2 * 4/3 pi r^3, inertia about the common centre (parallel axes)
    vs = 4 / 3 * math.pi * r ** 3
    assert v == pytest.approx(2 * vs, rel=0.03)
    assert com[0] == pytest.approx(0.005, abs=1e-4)
    Iyy = 2 * (0.4 * vs * r ** 2 + vs * 0.005 ** 2)
    assert inertia[1, 1] == pytest.approx(Iyy, rel=0.03)


def test_soybean_clump_dimensions():
    t = particles.soybean_clump(6.8e-3, 7.0e-3, 5.8e-3, n_samples=200_000)
    ext = np.abs(t.relative_positions).max(axis=0) + t.radii.max()
    assert 2 * (t.relative_positions[:, 0].max() + t.radii[0]) == pytest.approx(6.8e-3, rel=1e-9)
    assert ext[2] * 2 == pytest.approx(5.8e-3, rel=1e-9)
    assert t.volume_m3 < 4 * 4 / 3 * math.pi * (2.9e-3) ** 3  # overlap: less than the sum


# ---- materials ------------------------------------------------------------------------------
def test_restitution_damping_round_trip():
    # independent values: zeta = -ln e / sqrt(pi^2 + ln^2 e), evaluated by hand
    # (e = 0.5: 0.693147 / 3.217150 = 0.21545; e = 0.9: 0.105361 / 3.143361 = 0.033518)
    assert materials.damping_ratio_from_restitution(0.5) == pytest.approx(0.2155, abs=1e-4)
    assert materials.damping_ratio_from_restitution(0.9) == pytest.approx(0.03352, abs=1e-5)
    assert materials.damping_ratio_from_restitution(1.0) == 0.0
    kn, m = 3e4, 2e-4
    # a dashpot of damping ratio 0.21545 restitutes e = exp(-zeta pi / sqrt(1 - zeta^2)) = 0.5
    assert materials.restitution_from_damping(2 * 0.21545 * math.sqrt(m * kn), kn, m) == pytest.approx(0.5, rel=1e-4)
    assert materials.restitution_from_damping(2.0 * math.sqrt(m * kn), kn, m) == 0.0     # critically damped
    for e in (0.1, 0.4, 0.9, 1.0):
        cn = materials.dashpot_from_restitution(e, kn, m)
        assert materials.restitution_from_damping(cn, kn, m) == pytest.approx(e, rel=1e-12)
    with pytest.raises(ValueError, match="restitution"):
        materials.damping_ratio_from_restitution(0.0)


def test_moduli_and_timesteps():
    assert materials.young_modulus(materials.shear_modulus(2.6e6, 0.3), 0.3) == pytest.approx(2.6e6)
    assert materials.shear_modulus(2.6e6, 0.3) == pytest.approx(1e6)
    # Rayleigh step of the YADE_NOTES case (G 1e6, nu 0.3, rho 1200, r 3.5 mm): PWaveTimeStep 7.1e-5 = 0.17 t_R
    tr = materials.rayleigh_timestep(3.5e-3, 1200, 1e6, 0.3)
    assert 7.1e-5 / tr == pytest.approx(0.17, abs=0.01)
    assert materials.linear_critical_timestep(1e-4, 1e4) == pytest.approx(1e-4)


def test_series_material_constants():
    kg, kw = materials.series_material_constants(1e4, 1e4)
    assert kg * kw / (kg + kw) == pytest.approx(1e4) and kg / 2 == pytest.approx(1e4)
    kg, kw = materials.series_material_constants(2.8322e4, 5.6645e4)  # seed 002: rigid wall
    assert kg * kw / (kg + kw) == pytest.approx(5.6645e4, rel=1e-4)
    with pytest.raises(ValueError, match="grain_wall"):
        materials.series_material_constants(1e4, 3e4)


def test_viscel_material_constants():
    gg = dict(kn=1e4, ks=3e3, cn=0.5, cs=0.1)
    gw = dict(kn=1.5e4, ks=3e3, cn=0.8, cs=0.15)
    grain, wall = materials.viscel_material_constants(gg, gw)
    for name in ("kn", "ks", "cn", "cs"):   # YADE's series rule gives the contact values back
        assert grain[name] / 2 == pytest.approx(gg[name])
        assert grain[name] * wall[name] / (grain[name] + wall[name]) == pytest.approx(gw[name])
    grain, wall = materials.viscel_material_constants(dict(kn=1e4, ks=3e3, cn=0.5), dict(kn=1e4, ks=3e3, cn=0.5))
    assert grain["cs"] == wall["cs"] == 0.0
    with pytest.raises(ValueError, match="grain_wall: .*missing \\['cn'\\]"):
        materials.viscel_material_constants(gg, dict(kn=1e4, ks=3e3, cs=0.15))
    with pytest.raises(ValueError, match="grain_grain: .*unknown \\['kt'\\]"):
        materials.viscel_material_constants(dict(gg, kt=1.0), gw)
    with pytest.raises(ValueError, match="grain_wall: .*missing \\['cs'\\]"):   # cs on one side only
        materials.viscel_material_constants(gg, dict(kn=1e4, ks=3e3, cn=0.5))


def test_rumpf_round_trip_and_capillary_force():
    F = materials.rumpf_bridge_force(10.6e3, 7.5e-3, 0.4)
    assert F == pytest.approx(10.6e3 * 7.5e-3 ** 2 * 0.4 / 0.6)
    assert materials.rumpf_cohesion(F, 7.5e-3, 0.4) == pytest.approx(10.6e3)
    # YADE_NOTES pull test: Willett analytic peak 2 pi R gamma cos theta = 8.49e-4 N
    assert materials.capillary_peak_force(2e-3, 0.072, 20.0) == pytest.approx(8.49e-4, rel=2e-3)
    g = materials.surface_tension_for_force(8.49e-4, 2e-3, 20.0)
    assert g == pytest.approx(0.072, rel=2e-3)
    with pytest.raises(ValueError, match="porosity"):
        materials.rumpf_bridge_force(1.0, 1e-3, 1.0)
