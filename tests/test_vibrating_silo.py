"""Tests of the vibrating_silo scenario (seed 003): parameters, geometry, the pure
analysis functions on synthetic data with known answers, the scenario interface and
the paper table, a real YADE check that a vibrating panel moves grains, and one real
smoke run through the pipeline (with checks against independent expectations) and the
box-size study built from it."""
import copy
import json
import math
import os
import subprocess
import textwrap

import numpy as np
import pytest

from analysis import paper, pipeline, scenario, timeseries
from analysis import vibrating_silo as V
from silolib.geometry.box import vibrating_panel_box
from silolib.params import params_for_level
from silolib.params.vibrating_silo import LEVELS, VibratingSiloParams
from silolib.tables import read_table

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
YADE = os.path.join(REPO, "yade_scripts", "yade_noserver")


# ---------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------
def test_defaults_are_the_seed():
    p = VibratingSiloParams()
    assert (p.box_width_m, p.box_height_m, p.panels_per_wall) == (0.1, 0.5, 2)
    assert (p.n_grains, p.grain_diameter_m, p.grain_size_rel_std) == (50000, 4.65e-3, 0.10)
    assert p.grain_density_kg_m3 == 16.0
    assert (p.restitution_normal, p.restitution_tangential, p.friction_grain) == (0.9, 0.33, 0.3)
    assert p.orifice_open_time_s == 15.0
    # the seed's shear-rate estimates fix the meaning of "amplitude"
    p20 = VibratingSiloParams(frequency_Hz=20, amplitude_m=1.5e-3)
    p50 = VibratingSiloParams(frequency_Hz=50, amplitude_m=3e-3)
    assert p20.wall_shear_rate_estimate_per_s == pytest.approx(7.54, abs=0.01)   # "around 8"
    assert p50.wall_shear_rate_estimate_per_s == pytest.approx(37.7, abs=0.1)    # "38"


@pytest.mark.parametrize("bad, word", [
    (dict(frequency_Hz=-1.0, amplitude_m=0.001), "frequency_Hz"),
    (dict(frequency_Hz=20.0, amplitude_m=-0.001), "amplitude_m"),
    (dict(frequency_Hz=float("nan"), amplitude_m=0.001), "frequency_Hz"),
    (dict(amplitude_m=float("nan")), "amplitude_m"),
    (dict(orifice_diameter_m=0.1), "orifice_diameter_m"),
    (dict(orifice_diameter_m=0.2), "orifice_diameter_m"),
    (dict(orifice_diameter_m=0.004), "orifice_diameter_m"),     # smaller than the largest grain
    (dict(frequency_Hz=20.0, amplitude_m=0.006), "amplitude_m"),  # >= 5 % of the box
    (dict(frequency_Hz=20.0, amplitude_m=0.0), "amplitude_m"),    # f without A
    (dict(frequency_Hz=50.0, amplitude_m=0.004, panel_overhang_m=0.003), "panel_overhang_m"),
    (dict(n_grains=200000), "n_grains"),                          # column taller than the box
    (dict(orifice_open_time_s=3.0), "orifice_open_time_s"),       # before the fill ends
    (dict(frequency_Hz=200.0, amplitude_m=0.003), "reference_velocity_m_s"),
    (dict(grain_density_kg_m3=0.0), "grain_density_kg_m3"),
    (dict(restitution_normal=1.2), "restitution_normal"),
])
def test_bad_parameters_are_refused_naming_the_field(bad, word):
    with pytest.raises(ValueError, match=word):
        VibratingSiloParams(**bad)


def test_unknown_table_column_is_refused():
    with pytest.raises(ValueError, match="did you mean 'frequency_Hz'"):
        params_for_level("vibrating_silo", "quick", {"frequency_hz": "20"})


def test_contact_constants_formula():
    p = VibratingSiloParams()
    c = p.contact_constants()
    m, d = p.mean_grain_mass_kg, p.grain_diameter_m
    # kn from the design overlap: a wall impact of a mean grain at v_ref overlaps δ d
    assert math.sqrt(m / c["kn"]) * p.reference_velocity_m_s == pytest.approx(p.max_overlap_ratio * d)
    from silolib import materials
    assert materials.restitution_from_damping(c["cn_gg"], c["kn"], m / 2) == pytest.approx(0.9, abs=1e-9)
    assert materials.restitution_from_damping(c["cn_gw"], c["kn"], m) == pytest.approx(0.9, abs=1e-9)
    assert p.timestep_s() == pytest.approx(p.timestep_fraction * p.critical_timestep_s())


def test_tables_match_the_parameter_set():
    for level in ("smoke", "quick", "reference", "full"):
        header, rows, _ = read_table(os.path.join(REPO, "yade_scripts", "tables", f"vibrating_silo.{level}.table"))
        assert "description" in header and "level" in header
        for row in rows:
            assert row["level"] == level
            params_for_level("vibrating_silo", level,
                             {k: v for k, v in row.items() if k not in ("description", "level")})
    assert set(LEVELS) == {"smoke", "quick", "reference", "full"}


# ---------------------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------------------
def test_panel_box_groups_normals_and_orifice():
    W, H, D, e = 0.1, 0.5, 0.035, 0.006
    m = vibrating_panel_box(W, H, D, panels_per_wall=2, overhang=e, n_orifice_segments=64)
    panels = [g for g in m.groups if g.startswith("panel_")]
    assert len(panels) == 8
    for wall, normal in (("xmin", (1, 0, 0)), ("xmax", (-1, 0, 0)), ("ymin", (0, 1, 0)), ("ymax", (0, -1, 0))):
        for k in range(2):
            g = f"panel_{wall}_{k}"
            np.testing.assert_allclose(m.normals()[m.groups[g]], np.tile(normal, (2, 1)), atol=1e-12)
            assert m.area(g) == pytest.approx((W + 2 * e) * H / 2)
            z = m.centroids()[m.groups[g]][:, 2]
            assert np.all((z > k * H / 2) & (z < (k + 1) * H / 2))
    # orifice: inscribed 64-gon, area -> pi D^2/4; plate + lid = extended square
    n = 64
    assert m.area("outlet_lid") == pytest.approx(n / 2 * (D / 2) ** 2 * math.sin(2 * math.pi / n))
    assert m.area("outlet_lid") == pytest.approx(math.pi * D ** 2 / 4, rel=2e-3)
    assert m.area("bottom") + m.area("outlet_lid") == pytest.approx((W + 2 * e) ** 2)
    np.testing.assert_allclose(m.normals()[m.groups["bottom"]][:, 2], 1.0)
    with pytest.raises(ValueError, match="orifice_diameter"):
        vibrating_panel_box(W, H, 0.1)
    closed = vibrating_panel_box(W, H, D, overhang=e, extension_height=0.1, with_top=True)
    np.testing.assert_allclose(closed.normals()[closed.groups["top"]], np.tile((0, 0, -1), (2, 1)), atol=1e-12)
    assert closed.centroids()[closed.groups["top"]][:, 2] == pytest.approx(H + 0.1)
    assert closed.area("fill_extension") == pytest.approx(4 * (W + 2 * e) * 0.1)


# ---------------------------------------------------------------------------------------
# analysis on synthetic data with known answers
# ---------------------------------------------------------------------------------------
def test_janssen_fit_recovers_known_saturation_mass():
    rng = np.random.default_rng(3)
    Ms = 0.016
    M = np.linspace(0.002, 0.045, 12)
    Ma = V.janssen_apparent_mass(M, Ms) + rng.normal(0, 2e-5, M.size)
    f = V.fit_janssen(M, Ma)
    assert f.saturation_mass_kg == pytest.approx(Ms, rel=0.02)
    assert 0 < f.saturation_mass_se_kg < 0.01 * Ms
    assert abs(f.saturation_mass_kg - Ms) < 4 * f.saturation_mass_se_kg
    assert not f.hydrostatic and f.ratio_at_max < 0.5


def test_janssen_fit_of_a_hydrostatic_column():
    rng = np.random.default_rng(4)
    M = np.linspace(0.002, 0.045, 10)
    f = V.fit_janssen(M, M * (1 + rng.normal(0, 0.01, M.size)))
    assert f.hydrostatic
    assert f.inverse_saturation_per_kg < 3.0   # 1/M_s ~ 0 (M_s > 0.3 kg >> 0.045 kg)
    with pytest.raises(ValueError, match="NaN"):
        V.fit_janssen([0.01, np.nan], [0.01, 0.01])


def test_beverloo_fit_recovers_C_and_k():
    rho, d = 9.6, 4.65e-3
    D = np.array([0.025, 0.03, 0.035, 0.04, 0.05])
    W = V.beverloo_rate(D, 0.58, 1.6, rho, d) * (1 + np.random.default_rng(5).normal(0, 0.003, D.size))
    f = V.fit_beverloo(D, W, rho, d)
    assert f.C == pytest.approx(0.58, rel=0.05)
    assert f.k == pytest.approx(1.6, abs=0.2)
    assert f.C_se > 0 and f.k_se > 0
    with pytest.raises(ValueError, match="at least 3"):
        V.fit_beverloo(D[:2], W[:2], rho, d)
    assert V.beverloo_rate(0.005, 0.58, 1.6, rho, d) == 0.0


def _synthetic_discharge(kind, M0=0.02, W0=0.01, n=4000):
    if kind == "beverloo":
        T = M0 / W0
        t = np.linspace(0, T, n)
        m = W0 * t
    else:  # dM/dt = -c sqrt(M): M(t) = (sqrt(M0) - c t / 2)^2
        c = W0 / math.sqrt(M0)
        T = 2 * math.sqrt(M0) / c
        t = np.linspace(0, T, n)
        m = M0 - (math.sqrt(M0) - c * t / 2) ** 2
    return t, m, M0


def test_regime_classifier_known_answers():
    t, m, M0 = _synthetic_discharge("beverloo")
    r = V.classify_regime(t, m, M0)
    assert r.regime == "beverloo" and abs(r.exponent) < 0.02 and r.rate_ratio == pytest.approx(1, abs=0.01)
    t, m, M0 = _synthetic_discharge("torricelli")
    r = V.classify_regime(t, m, M0)
    assert r.regime == "torricelli" and r.exponent == pytest.approx(0.5, abs=0.02) and r.rate_ratio < 0.9
    with pytest.raises(ValueError, match="less than"):
        V.classify_regime(t[: len(t) // 10], m[: len(t) // 10], M0)


def test_shear_rate_helpers():
    t = np.linspace(0, 1, 997)
    assert V.oscillation_amplitude(7.5 * np.sin(2 * np.pi * 20 * t + 0.3)) == pytest.approx(7.5, rel=0.01)
    assert V.wall_shear_rate_estimate(50, 0.003, 0.1) == pytest.approx(4 * 2 * np.pi * 50 * 0.003 / 0.1)
    # outflow velocity W / (rho_B A) over the radius
    assert V.gravity_shear_rate(0.01, 10.0, 0.04) == pytest.approx(0.01 / (10 * np.pi * 0.04 ** 2 / 4) / 0.02)


def test_batch_apparent_mass_and_the_shared_moving_average():
    t = np.linspace(0, 2, 2001)
    fz = -V.GRAVITY * np.where(t <= 1, 0.01, 0.015)
    Ma = V.batch_apparent_mass(t, fz, [1.0, 2.0], 1.0)
    np.testing.assert_allclose(Ma, [0.01, 0.015], rtol=1e-12)
    assert V.moving_average is timeseries.moving_average      # no local copy left


def test_averaging_window_is_15_cycles_within_its_bounds():
    a = dict(outlet_open_time_s=15.0, vibration_start_s=5.0)
    assert V.averaging_window_s(dict(frequency_Hz=50.0, amplitude_m=0.003), a) == pytest.approx(0.3)   # 15/50 s
    assert V.averaging_window_s(dict(frequency_Hz=200.0, amplitude_m=0.001), a) == pytest.approx(0.1)  # floor
    assert V.averaging_window_s(dict(frequency_Hz=20.0, amplitude_m=0.0015), a) == pytest.approx(0.3)  # cap (0.75)
    assert V.averaging_window_s(dict(frequency_Hz=0.0, amplitude_m=0.0), a) == pytest.approx(0.1)
    short = dict(outlet_open_time_s=0.7, vibration_start_s=0.5)                  # a quarter of 0.2 s
    assert V.averaging_window_s(dict(frequency_Hz=20.0, amplitude_m=0.0015), short) == pytest.approx(0.05)


# ---------------------------------------------------------------------------------------
# the scenario interface, the paper table and the tolerance policy
# ---------------------------------------------------------------------------------------
def test_module_implements_the_interface():
    assert scenario.check_module(V, "vibrating_silo") is V
    assert scenario.analysis_module("vibrating_silo") is V
    assert [h.key for h in V.HEADLINES] == ["flow_rate_kg_per_s", "janssen_ratio_top",
                                            "apparent_over_bed_before_open", "wall_shear_rate_per_s"]
    assert set(V.STUDIES) == {"box_size"}
    st = V.STUDIES["box_size"]
    assert st.required_keys == ("runs", "comparison") and st.build is V.build_box_size
    assert os.path.exists(os.path.join(REPO, "yade_scripts", "tables", "vibrating_silo.box_size.table"))
    # pure code: no file discovery, no writing, no figures, no retired modules
    with open(V.__file__) as f:
        src = f.read()
    for word in ("import glob", "from analysis.figures", "import analysis.figures", "write_json", "write_csv", "analysis import studies",
                 "studies.", "GRAVITY = ", "def moving_average"):
        assert word not in src, word


def test_every_paper_entry_names_its_place_in_seed_003():
    assert len(V.PAPER) >= 15
    for name, entry in V.PAPER.items():
        assert entry.source.startswith("seed 003, "), name
        assert any(w in entry.source for w in ("Sec.", "Fig.")), name
        if isinstance(entry, paper.PaperValue):
            assert entry.relative_band <= paper.MAX_PLAIN_RELATIVE_TOLERANCE or entry.wide_reason, name
    # the claims and values the report picks by (f, A) all exist
    for names in (V.REGIME_CLAIMS.values(), V.SHEAR_VALUES.values()):
        assert set(names) <= set(V.PAPER)
    assert V.PAPER["wall_shear_rate_20Hz"].value == 8.0 and V.PAPER["wall_shear_rate_50Hz"].value == 38.0


def test_wall_shear_rate_verdicts_under_the_policy():
    # quick level (docs/vibrating_silo.md): 7.1 1/s at 20 Hz / 1.5 mm, 26.2 1/s at 50 Hz / 3 mm;
    # under the old +-50 % both were "reproduced", under +-25 % only the first is
    assert V.PAPER["wall_shear_rate_20Hz"].verdict(7.1) == paper.REPRODUCED
    assert V.PAPER["wall_shear_rate_50Hz"].verdict(26.2) == paper.NOT_REPRODUCED
    assert V.PAPER["wall_shear_rate_50Hz"].verdict(28.5) == paper.REPRODUCED          # 38 - 25 %
    assert V.PAPER["hydrostatic_fill"].verdict(1.051) == paper.REPRODUCED
    assert V.PAPER["hydrostatic_fill"].verdict(1.111) == paper.NOT_REPRODUCED
    assert V.PAPER["beverloo_C"].verdict(0.504) == paper.NOT_REPRODUCED


def _case(**kw):
    c = dict(frequency_Hz=0.0, amplitude_m=0.0, orifice_diameter_m=0.055, friction_wall=0.3,
             restitution_normal=V.DEFAULTS.restitution_normal, friction_grain=V.DEFAULTS.friction_grain,
             box_width_m=V.DEFAULTS.box_width_m, n_grains=2000, vibrate_during_fill=False)
    c.update(kw)
    return c


def test_base_runs_and_labels_follow_the_parameter_defaults():
    assert V.DEFAULTS == VibratingSiloParams()
    assert V.is_base(_case())
    assert not V.is_base(_case(restitution_normal=0.7))
    assert not V.is_base(_case(friction_grain=0.5))
    assert not V.is_base(_case(friction_wall=0.0))
    assert not V.is_base(_case(box_width_m=0.15))
    assert V.case_label(_case(restitution_normal=0.7, friction_grain=0.5)) == "static, e=0.7, mu=0.5"
    assert V.case_label(_case(frequency_Hz=50.0, amplitude_m=0.003, n_grains=4000), 2000) == \
        "50 Hz / 3 mm, 4000 grains"
    assert V.standard_grain_count([_case(), _case(), _case(n_grains=4000)]) == 2000


def test_summarize_fits_janssen_and_beverloo_on_synthetic_cases():
    """Cases with known answers: a still-filled column following Janssen (M_s = 16 g), a
    hydrostatic vibrating fill, and three static orifices on Beverloo's law (C = 0.58, k = 1.6)."""
    rho, d = 9.6, 9.3e-3
    M = np.linspace(0.003, 0.027, 9)
    common = dict(bed_mass_kg=0.0137, bulk_density_kg_m3=rho, grain_diameter_m=d, blocked=False,
                  regime="beverloo", regime_exponent=0.0, regime_exponent_se=0.05, wall_shear_rate_per_s=0.0,
                  wall_shear_rate_estimate_per_s=0.0, gravity_shear_rate_per_s=None, flow_rate_se_kg_per_s=1e-5,
                  apparent_over_bed_before_open=1.0, wall_fraction_before_open=0.0,
                  wall_fraction_during_discharge=0.0, max_overlap_over_radius=0.05,
                  fraction_samples_overlap_over_01r=0.0, cpu_time_s=1.0)
    cases = []
    for k, D in enumerate((0.045, 0.055, 0.065)):
        cases.append(_case(**common, state_id=f"s{k}", orifice_diameter_m=D, pour_mass_kg=list(M),
                           pour_apparent_mass_kg=list(V.janssen_apparent_mass(M, 0.016)),
                           flow_rate_kg_per_s=float(V.beverloo_rate(D, 0.58, 1.6, rho, d))))
    cases.append(_case(**dict(common, wall_shear_rate_per_s=7.1, wall_shear_rate_estimate_per_s=7.54),
                       state_id="v", frequency_Hz=20.0, amplitude_m=0.0015, vibrate_during_fill=True,
                       pour_mass_kg=list(M), flow_rate_kg_per_s=0.006,
                       pour_apparent_mass_kg=list(M * (1 + np.random.default_rng(4).normal(0, 0.01, M.size)))))
    s = V.summarize(cases)
    n = s.numbers
    assert n["janssen_Ms_static_kg"] == pytest.approx(0.016, rel=1e-4)
    assert n["janssen_vibrating_hydrostatic"] is True and n["janssen_ratio_vibrating"] == pytest.approx(1, abs=0.03)
    assert n["beverloo_C"] == pytest.approx(0.58, rel=1e-4) and n["beverloo_k"] == pytest.approx(1.6, rel=1e-4)
    assert [c["label"] for c in n["cases"]] == ["static"] * 3 + ["20 Hz / 1.5 mm"]
    verdicts = {r["headline"]: r["verdict"] for r in s.report}
    assert verdicts["janssen_static"] == paper.REPRODUCED
    assert verdicts["hydrostatic_fill"] == paper.REPRODUCED
    assert verdicts["beverloo_C"] == paper.REPRODUCED and verdicts["beverloo_k"] == paper.REPRODUCED
    assert verdicts["wall_shear_rate_20Hz"] == paper.REPRODUCED              # 7.1 vs 8, -11 %
    paper.check_rows(s.report, "test")
    assert len({r["headline"] for r in s.report}) == len(s.report)          # stable, distinct keys
    # a run at e = 0.7 is not a base run: it leaves the fits unchanged
    s2 = V.summarize(cases + [dict(cases[0], state_id="e07", restitution_normal=0.7,
                                   pour_apparent_mass_kg=list(M), flow_rate_kg_per_s=0.02)])
    assert s2.numbers["beverloo_C"] == n["beverloo_C"] and s2.numbers["janssen_Ms_static_kg"] == n["janssen_Ms_static_kg"]
    with pytest.raises(ValueError, match="no vibrating_silo case"):
        V.summarize([])


# ---------------------------------------------------------------------------------------
# real YADE: a moving panel moves a grain (kinematic facet velocity enters contacts)
# ---------------------------------------------------------------------------------------
PANEL_CHECK = textwrap.dedent("""
    import math, sys
    sys.path.insert(0, {repo!r})
    from yade import utils
    from yade.wrapper import *
    from silolib.geometry.box import vibrating_panel_box
    from yade_scripts.common.engines import add_mesh, engine_list
    from silolib import materials
    from silolib.constants import GRAVITY
    import __main__
    class Tick:
        def tick(self): pass
    __main__._silo_run = Tick()
    O.reset()
    KN_MATERIAL = 200.0          # [N/m]; a sphere-panel contact is kn/2 (series)
    mat = O.materials.append(ViscElMat(kn=KN_MATERIAL, ks=60.0, cn=0.002, cs=0.002, density=16.0,
                                       frictionAngle=math.atan(0.3)))
    mesh = vibrating_panel_box(0.1, 0.5, 0.03, overhang=0.006)
    faces = add_mesh(mesh, O.materials[mat])
    # floor drag: a sphere resting on a horizontal facet that moves along x
    floor = O.bodies.append(utils.facet([(1.0, -0.1, 0.0), (1.2, 0.1, 0.0), (0.8, 0.1, 0.0)],
                                        material=O.materials[mat], fixed=True))
    s_floor = O.bodies.append(utils.sphere((1.0, 0.03, 0.0046), 0.0047, material=O.materials[mat]))
    # normal push: a sphere touching panel xmin_0, which vibrates (20 Hz, 1.5 mm)
    s_wall = O.bodies.append(utils.sphere((-0.05 + 0.0047, 0.0, 0.1), 0.0047, material=O.materials[mat]))
    ids = faces["panel_xmin_0"]
    eng = [HarmonicMotionEngine(ids=ids, A=(0.0015, 0, 0), f=(20, 20, 20), fi=(-math.pi / 2, 0, 0)),
           TranslationEngine(ids=[floor], translationAxis=(1, 0, 0), velocity=0.05)]
    O.engines = engine_list("linear", gravity=(0, 0, -GRAVITY), kinematic_engines=eng, hook_period=10**9)
    # a stated fraction of the critical step of the sphere on the contact (series) stiffness kn/2
    TIMESTEP_FRACTION = 0.2
    m = 16.0 * 4.0 / 3.0 * math.pi * 0.0047 ** 3
    O.dt = TIMESTEP_FRACTION * materials.linear_critical_timestep(m, KN_MATERIAL / 2)
    O.run(int(0.2 / O.dt), True)
    vx_floor = O.bodies[s_floor].state.vel[0]
    x_wall = O.bodies[s_wall].state.pos[0]
    print("RESULT", vx_floor, x_wall, max(O.bodies[i].state.pos[0] for i in ids))
""")


def test_moving_panel_drags_and_pushes_a_sphere(tmp_path):
    script = tmp_path / "panel_check.py"
    script.write_text(PANEL_CHECK.format(repo=REPO))
    res = subprocess.run(["nice", "-n", "5", YADE, "-n", "-x", str(script)], capture_output=True, text=True, timeout=120, cwd=REPO)
    line = [l for l in res.stdout.splitlines() if l.startswith("RESULT")]
    assert line, res.stdout[-2000:] + res.stderr[-2000:]
    vx_floor, x_wall, panel_x = map(float, line[0].split()[1:])
    # friction drags it; a free sphere on a belt ends rolling without slip at 2/7 of the belt speed
    assert vx_floor == pytest.approx(2 / 7 * 0.05, rel=0.1)
    assert x_wall > -0.05 + 0.0047 + 0.001                # the inward-moving panel pushed it
    assert abs(panel_x + 0.05) <= 0.0015 + 1e-4                        # panel stays within ±A


# ---------------------------------------------------------------------------------------
# one real smoke run (20 Hz / 1.5 mm, still fill) through the pipeline
# ---------------------------------------------------------------------------------------
SMOKE_AMPLITUDE_M = 0.0015


@pytest.fixture(scope="module")
def smoke_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("vibrating_smoke")
    res = subprocess.run(["nice", "-n", "5", YADE, "-n", "-x", os.path.join(REPO, "yade_scripts", "vibrating_silo.py"),
                          "--level", "smoke", "--out", str(out), "--set", "frequency_Hz=20",
                          "--set", f"amplitude_m={SMOKE_AMPLITUDE_M}"],
                         capture_output=True, text=True, timeout=240, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def _smoke_record(out):
    from analysis import io
    (rec,) = io.completed_runs(str(out), "vibrating_silo")
    return rec


def test_smoke_run_records_what_the_analysis_needs(smoke_out):
    rec = _smoke_record(smoke_out)
    assert rec.completed
    for name in ("bottom_force", "discharged_mass", "kinetic_energy", "wall_shear_rate", "force_panel_xmin_0",
                 "force_panel_ymax_1", "mass_in_silo", "panel_xmin_0_x"):
        assert name in rec.time_series
    x = rec.series("panel_xmin_0_x")
    assert x.max() - x.min() == pytest.approx(2 * SMOKE_AMPLITUDE_M, rel=0.1)   # the panel moved ±A
    # grain balance against the count the parameters asked for (exact: integers), and the
    # exit log holds one entry per discharged grain
    bal = rec.attrs["grain_balance"]
    assert bal["created"] == rec.params["n_grains"]
    assert bal["in_scene"] + bal["discharged"] + bal["removed"] + bal["left_uncounted"] == rec.params["n_grains"]
    assert len(rec.fields["exit_time"].data) == bal["discharged"] > 0


def test_smoke_janssen_ratio_within_the_janssen_bounds(smoke_out):
    """Independent expectation: a still-filled column of height H in a square box of side
    W with wall friction mu_w carries M_app/M = (1 - e^-x)/x, x = H/lambda, lambda =
    W/(4 K mu_w) (Janssen).  The wall stress ratio K cannot exceed 1 (walls no more loaded
    than the bottom), which bounds M_app/M from below; walls that hold grains up bound it
    by 1 from above.  The smoke column (H ~ 0.3 W, still fill) must lie between; +0.02 above
    1 because the last batch has settled only 0.25 s (its bottom force still carries the
    deceleration of the last grains: the first batch of the same fill reads 1.007)."""
    rec = _smoke_record(smoke_out)
    c = V.analyze_run(rec)
    assert not rec.params["vibrate_during_fill"]
    H, W, mu_w = c["column_height_m"], rec.params["box_width_m"], rec.params["friction_wall"]
    x = H / (W / (4 * 1.0 * mu_w))
    lower = (1 - math.exp(-x)) / x
    assert 0.2 < H / W < 0.5 and lower > 0.8                 # the bound is a real constraint here
    assert lower <= c["janssen_ratio_top"] <= 1.02
    assert c["janssen_ratio_top"] == pytest.approx(c["pour_apparent_mass_kg"][-1] / c["pour_mass_kg"][-1])


def test_smoke_analyze_run_is_one_flat_json_dict(smoke_out):
    rec = _smoke_record(smoke_out)
    c = V.analyze_run(rec)
    for h in V.HEADLINES:
        assert h.key in c
    for k, v in c.items():
        assert v is None or isinstance(v, (bool, int, float, str)) or \
            (isinstance(v, list) and all(x is None or isinstance(x, float) for x in v)), k
        assert not (isinstance(v, float) and not math.isfinite(v)), k
    json.dumps(c, allow_nan=False)
    assert c["wall_shear_rate_estimate_per_s"] == pytest.approx(
        VibratingSiloParams(frequency_Hz=20, amplitude_m=SMOKE_AMPLITUDE_M).wall_shear_rate_estimate_per_s)


def test_smoke_pipeline_writes_summary_and_figures(smoke_out):
    s = pipeline.analyze_scenario(str(smoke_out), "vibrating_silo")
    on_disk = json.loads((smoke_out / "vibrating_silo" / "summary.json").read_text())
    for key in ("janssen_Ms_static_kg", "janssen_Ms_vibrating_kg", "beverloo_C", "beverloo_k", "cases",
                "level", "cpu_time_s", "particle_steps_per_s", "figures", "report", "notes"):
        assert key in s and key in on_disk
    assert s["level"] == "smoke" and s["n_runs"] == 1
    c = s["cases"][0]
    for key in ("frequency_Hz", "amplitude_m", "orifice_diameter_m", "flow_rate_kg_per_s", "regime",
                "wall_shear_rate_per_s", "label"):
        assert key in c
    assert c["label"] == "20 Hz / 1.5 mm"
    assert len(s["figures"]) >= 5
    for f in s["figures"]:
        assert (smoke_out / f).exists() and (smoke_out / f).with_suffix(".csv").exists()
    rows = {r["headline"]: r for r in s["report"]}
    assert "wall_shear_rate_20Hz" in rows and "regime_20Hz_1.5mm_D55" in rows
    # the stored box-size study is read when the folder has none
    assert rows["box_size_flow_rate_ratio"]["note"].startswith("docs/studies/vibrating_silo_box_size.json")


def test_box_size_study_build_on_copies_of_the_smoke_run(smoke_out, tmp_path):
    """Known answers from one run and three edited copies: a static twin whose discharged
    mass is halved (W_static = W/2), and both in a 1.5x box with 2.25x the grains (same
    data): the flow-rate ratio is 1, the scaled rate with 4 v_wall/W is 1.5x larger in the
    large box (its estimated shear rate is 1/1.5), and with the measured shear rate 1."""
    vib = _smoke_record(smoke_out)

    def edited(rec, state_id, static=False, large=False):
        r = copy.deepcopy(rec)
        r.state_id = state_id
        if static:
            r.params.update(frequency_Hz=0.0, amplitude_m=0.0)
            r.time_series["discharged_mass"].data = 0.5 * r.time_series["discharged_mass"].data
        if large:
            r.params.update(box_width_m=0.15, n_grains=int(2.25 * r.params["n_grains"]))
        return r

    runs = [vib, edited(vib, "static_small", static=True), edited(vib, "vib_large", large=True),
            edited(vib, "static_large", static=True, large=True)]
    data = V.build_box_size(runs)
    assert len(data["runs"]) == 4
    assert all(r["static_rate_from"] == "same box" for r in data["runs"])
    c = data["comparison"]
    assert (c["small_box_m"], c["large_box_m"]) == (0.1, 0.15)
    assert c["large_over_small_flow_rate"] == pytest.approx(1.0)
    assert c["scaled_rate_ratio_estimated_shear"] == pytest.approx(1.5)
    assert c["scaled_rate_ratio_measured_shear"] == pytest.approx(1.0)
    w = data["runs"][1]
    assert w["frequency_Hz"] > 0 and w["static_rate_kg_per_s"] == pytest.approx(0.5 * w["early_rate_kg_per_s"])
    rows = V.box_size_rows(dict(data, source="test"))
    assert [r["verdict"] for r in rows] == [paper.NOT_REPRODUCED, paper.NOT_REPRODUCED]   # 1.0 not < 1; 1.5
    from analysis.figures import vibrating_silo as F
    paths = F.draw_study("box_size", str(tmp_path), runs, data)
    assert [os.path.basename(p) for p in paths] == ["fig9_box_size.csv", "fig9_box_size.png",
                                                   "fig10_scaled_rate.csv", "fig10_scaled_rate.png"]
    with pytest.raises(ValueError, match="2 static runs match"):
        V.build_box_size(runs + [edited(vib, "static_small_2", static=True)])
    assert V.build_box_size([vib])["comparison"] is None
    assert V.box_size_rows(dict(comparison=None, source="x"))[0]["verdict"] == paper.NOT_REPRODUCED


def test_early_flow_rate_and_scaled_rate():
    from analysis.vibrating_silo import early_flow_rate, scaled_flow_rate
    t = np.linspace(0.0, 5.0, 501)
    m = np.where(t > 3.0, 0.004 * (t - 3.0), 0.0)          # 4 g/s from the opening at 3 s
    assert abs(early_flow_rate(t, m, 3.0) - 0.004) < 1e-12
    assert np.isnan(early_flow_rate(t[:300], m[:300], 3.0))   # no sample in the window
    assert abs(scaled_flow_rate(0.009, 0.006, 20.0) - 1.5e-4) < 1e-15
    with pytest.raises(ValueError, match="wall_shear_rate_per_s"):
        scaled_flow_rate(0.009, 0.006, 0.0)


def test_stored_speed_error_findings_name_existing_sources():
    from analysis import speed_error
    with open(os.path.join(REPO, "docs", "speed_error", "vibrating_silo.json")) as f:
        stored = json.load(f)
    findings = speed_error.check_findings(stored, "docs/speed_error/vibrating_silo.json")
    assert len(findings) >= 3
    for item in findings:
        first = item["source"].split()[0].rstrip(",;")
        assert os.path.exists(os.path.join(REPO, first)), item["source"]


# ---------------------------------------------------------------------------------------
# wall shear rate where the walls act; Beverloo with k fixed and the joint region
# ---------------------------------------------------------------------------------------
def test_band_shear_rate_of_a_linear_profile_is_the_seeds_estimate():
    """Opposite walls at +-v, neighbouring walls in opposite phase, a linear profile to 0 at
    the centre: the band gradient is 2 v / W per axis and the pure shear rate 4 v / W."""
    W, v, nb = 0.1, 0.01, 10
    edges = np.linspace(-W / 2, W / 2, nb + 1)
    c = 0.5 * (edges[1:] + edges[:-1])
    px = np.tile(2 * v / W * c, (3, 1))       # v_x(x) = 2 v x / W
    py = -px                                  # the y walls move the other way
    g = V.band_shear_rate(px, py, edges, 0.01)
    assert g == pytest.approx(np.full(3, 4 * v / W))
    assert V.band_shear_rate(px, py, edges, 0.03) == pytest.approx(np.full(3, 4 * v / W))
    px[:, 0] = np.nan                         # an empty bin is left out of its band's mean
    assert np.all(np.isnan(V.band_shear_rate(px, py, edges, 0.01)))
    assert V.band_shear_rate(px, py, edges, 0.02) == pytest.approx(np.full(3, (2 * v / W * (c[-2:].mean() - c[1]) /
                                                                                 (c[-2:].mean() - c[:2].mean())) + 2 * v / W))


def test_band_shear_rate_refuses_bad_bands():
    edges = np.linspace(-0.05, 0.05, 11)
    p = np.zeros((2, 10))
    with pytest.raises(ValueError, match="band_width_m: .* wider than half the box"):
        V.band_shear_rate(p, p, edges, 0.06)
    with pytest.raises(ValueError, match="band_width_m: .* narrower than one profile bin"):
        V.band_shear_rate(p, p, edges, 0.005)
    with pytest.raises(ValueError, match="profile_x, profile_y"):
        V.band_shear_rate(p[:, :5], p, edges, 0.01)


def test_beverloo_fixed_k_known_answer_and_refusals():
    rho, d, C = 10.0, 0.005, 0.58
    D = np.array([0.03, 0.035, 0.04, 0.047, 0.055])
    W = V.beverloo_rate(D, C, 1.5, rho, d)
    f = V.fit_beverloo_fixed_k(D, W, rho, d, k=1.5)
    assert f.C == pytest.approx(C, rel=1e-12) and f.C_se < 1e-12 and f.k == 1.5
    noisy = W * (1 + 0.02 * np.array([1, -1, 1, -1, 0.5]))
    g = V.fit_beverloo_fixed_k(D, noisy, rho, d, k=1.5)
    assert abs(g.C - C) < 3 * g.C_se and 0.001 < g.C_se < 0.05
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="^k: the fixed Beverloo k must be > 0"):
            V.fit_beverloo_fixed_k(D, W, rho, d, k=bad)
    with pytest.raises(ValueError, match="orifice_diameter: every orifice must exceed k d"):
        V.fit_beverloo_fixed_k([0.005, 0.04], [1e-3, 2e-3], rho, d, k=1.5)


def test_beverloo_joint_region_covers_the_truth_and_shrinks_with_noise():
    rho, d = 10.0, 0.005
    D = np.array([0.03, 0.035, 0.04, 0.047, 0.055])
    W = V.beverloo_rate(D, 0.58, 1.5, rho, d) * (1 + 0.02 * np.array([1, -1, 1, -1, 0.5]))
    fit = V.fit_beverloo(D, W, rho, d)
    Cg, kg, ratio, level = V.beverloo_confidence_region(D, W, rho, d, fit)
    assert ratio.min() == pytest.approx(1.0, abs=1e-3) and level > 1
    i, j = np.argmin(abs(kg - 1.5)), np.argmin(abs(Cg - 0.58))
    assert ratio[i, j] <= level                     # the true (C, k) lies inside the 95 % region
    mid = len(kg) // 2                               # k at its fit: C 4 se off lies outside
    assert kg[mid] == pytest.approx(fit.k) and ratio[mid, 0] > level and ratio[mid, -1] > level
    with pytest.raises(ValueError, match="at least 3 orifices"):
        V.beverloo_confidence_region(D[:2], W[:2], rho, d, fit)
