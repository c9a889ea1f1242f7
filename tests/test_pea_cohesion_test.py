"""pea_cohesion_test: parameters, the periodic cell helpers, the Mohr–Coulomb fit and
the calibration on synthetic data with known answers, the scenario interface, bad
input through the scene, and the smoke level (a dry packing has no cohesion)."""
import dataclasses
import glob
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from analysis import paper, scenario  # noqa: E402
from analysis import pea_cohesion_test as ct  # noqa: E402
from silolib.geometry import periodic  # noqa: E402
from silolib.params import params_for_level  # noqa: E402
from silolib.params.pea_cohesion_test import LEVELS, PeaCohesionTestParams, check_run_options  # noqa: E402
from silolib.params.pea_silo import PeaSiloParams  # noqa: E402
from silolib.tables import RUN_COLUMNS, read_sweep_table, read_table  # noqa: E402

TABLES = os.path.join(ROOT, "yade_scripts", "tables")


# ---- parameters ----------------------------------------------------------------------
def test_grain_values_are_the_pea_silos():
    p, q = PeaCohesionTestParams(), PeaSiloParams()
    for f in dataclasses.fields(p):
        if f.name in {g.name for g in dataclasses.fields(q)} and f.name not in ("timestep_fraction", "seed"):
            assert getattr(p, f.name) == getattr(q, f.name), f.name
    assert p.timestep_fraction == params_for_level("pea_silo", "reference").timestep_fraction
    # γ̇ = I sqrt(σ/ρ)/d
    assert p.shear_rate_per_s == pytest.approx(1e-3 * math.sqrt(1000 / 1160) / 0.00664)


@pytest.mark.parametrize("bad, name", [(dict(normal_stress_Pa=0.0), "normal_stress_Pa"),
                                       (dict(normal_stress_Pa=-500.0), "normal_stress_Pa"),
                                       (dict(surface_tension_N_per_m=-1.0), "surface_tension_N_per_m"),
                                       (dict(inertial_number=0.5), "inertial_number"),
                                       (dict(n_grains=10), "n_grains")])
def test_bad_parameters_refused(bad, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        PeaCohesionTestParams(**bad)


def test_run_options_checked():
    ok = dict(max_shear_strain=0.3, steady_from_strain=0.15, compaction_time_s=1.5)
    assert check_run_options(ok) is ok
    with pytest.raises(ValueError, match="^steady_from_strain: "):
        check_run_options(dict(ok, steady_from_strain=0.3))
    with pytest.raises(ValueError, match="^compaction_time_s: "):
        check_run_options(dict(ok, compaction_time_s=0))
    assert set(LEVELS) == {"smoke", "reference"}        # no quick level: the calibration is the reference's


# ---- the periodic cell -----------------------------------------------------------------
def test_periodic_cell_size_and_cloud():
    d = np.full(100, 0.01)
    L = periodic.periodic_cell_size(d, 0.3)
    assert L ** 3 * 0.3 == pytest.approx(100 * math.pi / 6 * 0.01 ** 3)
    c = periodic.periodic_random_cloud(d, L, seed=4)
    assert c.shape == (100, 3) and np.all((c >= 0) & (c < L))
    assert periodic.min_image_gaps(c, d / 2, L).min() >= 0.0          # no overlap, periodic images included
    # the minimum image: two spheres across the boundary touch
    gaps = periodic.min_image_gaps(np.array([[0.001, 0.5, 0.5], [0.999, 0.5, 0.5]]), np.array([0.001, 0.001]), 1.0)
    assert gaps[0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="^cell_size: "):
        periodic.periodic_random_cloud(np.full(50, 0.01), periodic.periodic_cell_size(np.full(50, 0.01), 0.7), 1,
                                       max_tries=50)
    with pytest.raises(ValueError, match="^solid_fraction: "):
        periodic.periodic_cell_size(d, 0.8)


def test_servo_strain_rate_known_answers():
    # below the target: compress; the strain that removes 30 % of the error at E per tick
    r = periodic.servo_strain_rate(800.0, 1000.0, stiffness_Pa=1e6, tick_s=1e-3, max_rate_per_s=10.0, loop=0.3)
    assert r == pytest.approx(-0.3 * 200 / (1e6 * 1e-3))
    assert periodic.servo_strain_rate(1200.0, 1000.0, 1e6, 1e-3, 10.0, 0.3) == pytest.approx(0.06)
    assert periodic.servo_strain_rate(0.0, 1000.0, 1e-12, 1e-3, 2.0) == -2.0            # no contact: at the cap
    with pytest.raises(ValueError, match="^target_Pa: "):
        periodic.servo_strain_rate(0.0, 0.0, 1e6, 1e-3, 1.0)


def _hold(servo_fn, drift=0.2, E_true=5e5, tick=2.5e-4, target=1000.0, n=3000):
    """A flowing bed: elastic at E_true about the target, dilating at ``drift`` [1/s]."""
    eps, sig = 0.0, target
    for _ in range(n):
        r = servo_fn(sig)
        eps += (-r - drift) * tick
        sig = target + E_true * eps
    return sig


def test_pi_servo_removes_the_droop_of_a_flowing_bed():
    E_est, tick = 5e6, 2.5e-4            # the estimate 10x the flowing bed's tangent stiffness
    droop = _hold(lambda s: periodic.servo_strain_rate(s, 1000.0, E_est, tick, 1.4, 0.5), tick=tick)
    assert droop == pytest.approx(500.0, rel=0.02)          # P: error = drift / (kp E_true / target)
    pi = periodic.StressServo(1000.0, 1.4, loop=0.5, integral_ticks=50)
    assert _hold(lambda s: pi.rate(s, E_est, tick), tick=tick) == pytest.approx(1000.0, rel=0.005)
    with pytest.raises(ValueError, match="^integral_ticks: "):
        periodic.StressServo(1000.0, 1.0, integral_ticks=0)


# ---- analysis on synthetic data ------------------------------------------------------
def test_block_mean_se_and_running_peak():
    m, se = ct.block_mean_se([1, 1, 3, 3, 5, 5, 7, 7, 9, 9], n_blocks=5)
    assert m == 5.0 and se == pytest.approx(np.std([1, 3, 5, 7, 9], ddof=1) / math.sqrt(5))
    with pytest.raises(ValueError, match="^values: "):
        ct.block_mean_se([1.0, 2.0], n_blocks=5)
    g = np.linspace(0, 0.3, 31)
    tau = np.where((g >= 0.1) & (g <= 0.12), 200.0, 100.0)
    k, peak = ct.running_peak(g, tau, 0.02)
    assert g[k] == pytest.approx(0.1) and peak == pytest.approx(200.0)


def test_mohr_coulomb_fit_recovers_a_synthetic_line():
    s = np.array([1000.0, 2000.0, 4000.0, 1000.0, 2000.0, 4000.0])
    fit = ct.mohr_coulomb_fit(s, 500.0 + 0.4 * s)
    assert fit["c"] == pytest.approx(500.0) and fit["mu"] == pytest.approx(0.4)
    assert fit["c_se"] == pytest.approx(0.0, abs=1e-6) and fit["tensile_strength"] == pytest.approx(1250.0)
    assert fit["friction_angle_deg"] == pytest.approx(math.degrees(math.atan(0.4)))
    # noisy points with known errors: the intercept within 3 SE over many draws, SE ~ the spread
    rng = np.random.default_rng(1)
    cs, ses = [], []
    for _ in range(400):
        f = ct.mohr_coulomb_fit(s, 500.0 + 0.4 * s + rng.normal(0, 30.0, s.size), np.full(s.size, 30.0))
        cs.append(f["c"]); ses.append(f["c_se"])
    assert abs(np.mean(cs) - 500.0) < 3 * np.std(cs) / math.sqrt(len(cs))
    assert np.std(cs) == pytest.approx(np.mean(ses), rel=0.25)


@pytest.mark.parametrize("sigma, match", [([1000.0, 1000.0, 2000.0], "2 distinct"),
                                          ([1000.0, 2000.0, 0.0], "normal stresses > 0"),
                                          ([1000.0, 2000.0], "2 distinct")])
def test_mohr_coulomb_needs_three_normal_stresses(sigma, match):
    with pytest.raises(ValueError, match=f"^normal_stress_Pa: .*{match}"):
        ct.mohr_coulomb_fit(sigma, np.ones(len(sigma)))


def test_calibrate_surface_tension_and_rumpf():
    g = [0.0, 1.0, 2.0, 4.0]
    c = [0.0, 1000.0, 2000.0, 4000.0]
    se = [10.0, 20.0, 20.0, 40.0]
    gamma, gse = ct.calibrate_surface_tension(g, c, se, 1060.0)
    assert gamma == pytest.approx(1.06) and gse == pytest.approx(math.hypot(0.94 * 20, 0.06 * 20) / 1000)
    assert ct.calibrate_surface_tension(g, c, se, 5000.0) == (None, None)          # beyond the measured curve
    assert ct.rumpf_surface_tension(0.1) == pytest.approx(1.59, abs=0.005)         # docs/pea_silo.md table
    assert ct.rumpf_surface_tension(1.0) == pytest.approx(15.9, abs=0.05)


def _curve_entry(g, c, mu=0.3, protocol="at_shear_start"):
    fit = dict(c=c, c_se=0.05 * c + 10, mu=mu, mu_se=0.01, tensile_strength=c / mu,
               tensile_strength_se=(0.05 * c + 10) / mu)
    return dict(surface_tension_N_per_m=g, bridges_formed="none" if g == 0 else protocol, n_runs=6,
                cpu_time_s=600.0, steady=fit, peak=fit,
                normal_stresses_Pa=[1000.0, 2000.0, 4000.0], note="")


def test_calibration_and_the_calibrated_sweep_table():
    curve = [_curve_entry(0.0, 0.0), _curve_entry(1.59, 60.0), _curve_entry(3.97, 150.0), _curve_entry(15.9, 600.0),
             _curve_entry(100.0, 11000.0)]
    cal = ct.calibration(curve)
    assert cal["gamma_N_per_m"] == [0.0, 1.59, 3.97, 15.9, 100.0]
    assert cal["rumpf"]["0.1"]["bulk_cohesion_Pa"] == pytest.approx(60.0, rel=0.01)
    assert cal["rumpf"]["0.1"]["ratio"] == pytest.approx(60.0 / 1060.0, rel=0.01)
    g = cal["calibrated"]["1"]
    assert 15.9 < g < 100.0 and np.interp(g, cal["gamma_N_per_m"], cal["bulk_cohesion_Pa"]) == pytest.approx(10600.0)
    assert cal["calibrated_tensile"]["1"] < g        # c/μ reaches 10.6 kPa at a weaker bridge
    text = ct.calibrated_sweep_table(cal, seeds=(1, 2))
    path = os.path.join(ROOT, "tests", "_tmp_calibrated.table")
    try:
        with open(path, "w") as f:
            f.write(text)
        _, rows, _ = read_table(path)
    finally:
        os.unlink(path)
    assert len(rows) == 2 * len(ct.SILO_SWEEP_C_OVER_CMAX)
    for r in rows:
        p = params_for_level("pea_silo", r["level"], {k: v for k, v in r.items() if k not in RUN_COLUMNS})
        assert p.bridge_surface_tension_N_per_m == pytest.approx(cal["calibrated"][r["cohesion_over_cmax"]], rel=1e-5)
    with pytest.raises(ValueError, match="^cal: "):
        ct.calibrated_sweep_table(dict(calibrated={"0.1": None}))


def test_module_implements_the_scenario_interface():
    assert scenario.check_module(ct, "pea_cohesion_test") is ct
    assert ct.PAPER["c_max"].value == 10600.0 and ct.PAPER["c_max"].source.startswith("seed 000, Sec. 2")
    rows = ct.report_rows([_curve_entry(0.0, 5.0), _curve_entry(15.9, 600.0)],
                          ct.calibration([_curve_entry(0.0, 5.0), _curve_entry(15.9, 600.0)]))
    paper.check_rows(rows, "test")
    by = {r["headline"]: r for r in rows}
    assert by["rumpf_cohesion_at_cmax"]["verdict"] == "not reproduced"       # 600 Pa against 10.6 kPa
    assert "zero within" in by["bulk_cohesion_g0"]["note"]
    # measured only below Rumpf's γ for c_max: that row has no number, so no verdict on it
    short = [_curve_entry(0.0, 5.0), _curve_entry(3.97, 130.0)]
    by = {r["headline"]: r for r in ct.report_rows(short, ct.calibration(short))}
    assert by["rumpf_cohesion_at_cmax"]["verdict"] == paper.NOT_RESOLVED
    assert "not measured" in by["rumpf_cohesion_at_cmax"]["not_resolved_why"]


@pytest.mark.parametrize("name", ["smoke", "reference"])
def test_tables_valid(name):
    header, rows, _ = read_table(os.path.join(TABLES, f"pea_cohesion_test.{name}.table"))
    ids = {params_for_level("pea_cohesion_test", r["level"],
                            {k: v for k, v in r.items() if k not in RUN_COLUMNS}).state_id for r in rows}
    assert len(ids) == len(rows) and all(r["level"] == name for r in rows)
    by_g = {}
    for r in rows:
        by_g.setdefault(float(r["surface_tension_N_per_m"]), set()).add(float(r["normal_stress_Pa"]))
    assert len(by_g[0.0]) >= 3                                           # the dry known answer: 3 normal stresses
    if name == "reference":
        assert all(len(v) >= 3 for v in by_g.values())
        for cr in (0.1, 0.25, 1.0):                                      # Rumpf's own γ are measured
            assert any(abs(g - ct.rumpf_surface_tension(cr)) < 0.01 for g in by_g)
    rows = read_sweep_table(os.path.join(TABLES, "pea_cohesion_test.sweep.table"))
    assert sum("reference" in r["roles"] for r in rows) == 1


# ---- through the scene ---------------------------------------------------------------
def _scene(out, *sets, level="smoke", timeout=300):
    cmd = [os.path.join(ROOT, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(ROOT, "yade_scripts", "pea_cohesion_test.py"), "--level", level, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_a_test_without_normal_stress_is_refused(tmp_path):
    r = _scene(tmp_path, "normal_stress_Pa=0", timeout=60)
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith("error: normal_stress_Pa: "), r.stderr[-1500:]
    assert not glob.glob(str(tmp_path / "**" / "*.h5"), recursive=True)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The smoke table through the driver (3 dry rows, 1 wet row), then the pipeline."""
    out = tmp_path_factory.mktemp("cohesion_smoke")
    r = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--only", "pea_cohesion_test",
                        "--out", str(out), "-j", "2"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return dict(out=out, summary=json.load(open(out / "pea_cohesion_test" / "summary.json")))


def test_smoke_dry_packing_has_no_cohesion(smoke):
    """Known answer: dry frictional spheres have no cohesion; the Mohr–Coulomb intercept of
    the three dry smoke tests is 0 within 2 standard errors, and small against the normal
    stresses (|c| < 0.1 σ_max: a wet packing with bridges of a few N/m gives c of kPa)."""
    curve = {e["surface_tension_N_per_m"]: e for e in smoke["summary"]["cohesion_curve"]}
    fit = curve[0.0]["steady"]
    assert fit is not None and fit["n_normal_stresses"] == 3
    assert abs(fit["c"]) <= ct.ZERO_COHESION_SE * fit["c_se"]
    assert abs(fit["c"]) < 0.1 * max(curve[0.0]["normal_stresses_Pa"])
    assert 0.1 < fit["mu"] < 0.6                          # frictional spheres (μ_grain = 0.3), no rolling resistance


def test_smoke_runs_hold_the_normal_stress_and_record_the_bridges(smoke):
    cases = smoke["summary"]["cases"]
    for c in cases:
        # the servo holds σ_n on the shear plane within 15 % of the row's target (a 250-grain cell)
        assert c["steady_normal_stress_Pa"] == pytest.approx(c["normal_stress_target_Pa"], rel=0.15)
        assert 0.5 < c["solid_fraction_compacted"] < 0.65
    wet = [c for c in cases if c["surface_tension_N_per_m"] > 0]
    dry = [c for c in cases if c["surface_tension_N_per_m"] == 0]
    assert wet and all(c["mean_liquid_bridges"] > 0 for c in wet) and all(c["mean_liquid_bridges"] == 0 for c in dry)
    assert all(c["stale_shear_bias_Pa"] == pytest.approx(0.0, abs=1e-6) for c in dry)   # dry: both stresses agree
    s = smoke["summary"]
    paper.check_rows(s["report"], "cohesion smoke")
    assert {"pea_cohesion_test/figures/pea_cohesion_test_shear.png",
            "pea_cohesion_test/figures/pea_cohesion_test_calibration.png"} <= set(s["figures"])
    assert set(s["cohesion_calibration"]) >= {"gamma_N_per_m", "bulk_cohesion_Pa", "bulk_cohesion_se_Pa", "calibrated"}


def test_smoke_bridges_switch_on_at_the_shear_start_only_when_asked(smoke):
    """The two bridge protocols, read from the run files: dry-compacted bridges carry no
    surface tension until the shear starts and the row's γ after it; wet-compacted ones
    carry it from the first sample.  The summary keeps the protocol per case and has a
    calibration per protocol."""
    from analysis import io
    seen = set()
    for path in glob.glob(str(smoke["out"] / "pea_cohesion_test" / "runs" / "*.h5")):
        run = io.read_run(path)
        p = ct.run_params(run)
        if not p.wet:
            assert "bridge_surface_tension" not in run.time_series
            continue
        t = np.asarray(run.time_series["time"].data, float)
        g = np.asarray(run.time_series["bridge_surface_tension"].data, float)
        before = t < float(run.attrs["shear_start_time_s"]) - 1e-12
        assert before.any() and (~before).sum() >= 5
        assert np.all(g[~before][1:] == pytest.approx(p.surface_tension_N_per_m))
        if p.bridges_formed == "at_shear_start":
            assert np.all(g[before] == 0.0)
        else:   # (a sample before the first contact has no interaction to read)
            on = g[before][g[before] > 0]
            assert on.size >= 0.8 * before.sum() and np.all(on == pytest.approx(p.surface_tension_N_per_m))
        assert run.attrs["bridges_formed"] == p.bridges_formed
        seen.add(p.bridges_formed)
    assert seen == {"at_shear_start", "before_compaction"}
    s = smoke["summary"]
    assert {c["bridges_formed"] for c in s["cases"]} == {"none", "at_shear_start", "before_compaction"}
    assert set(s["cohesion_calibration_by_protocol"]) == {"at_shear_start", "before_compaction"}
    assert s["cohesion_calibration"]["bridges_formed"] == ct.ADOPTED_PROTOCOL


def test_a_stored_run_without_the_protocol_reads_as_compacted_wet():
    """A run written before ``bridges_formed`` existed had its bridges on from the start:
    its stored parameters rebuild with the legacy value, not the default, and keep their id."""
    stored = dataclasses.asdict(PeaCohesionTestParams(surface_tension_N_per_m=1.59, bridges_formed="before_compaction"))
    del stored["bridges_formed"]
    p = PeaCohesionTestParams.from_stored(stored)
    assert p.bridges_formed == "before_compaction"
    assert p.state_id == PeaCohesionTestParams(surface_tension_N_per_m=1.59,
                                               bridges_formed="before_compaction").state_id
    assert PeaCohesionTestParams().bridges_formed == "at_shear_start"
    # a dry test has no bridges: one state under either protocol
    assert PeaCohesionTestParams(bridges_formed="before_compaction").state_id == PeaCohesionTestParams().state_id
    assert PeaCohesionTestParams(surface_tension_N_per_m=1.59).state_id != p.state_id
