"""pea_silo: parameters, Rumpf mapping, the scenario interface, analysis on synthetic
data, one real smoke run (made once for the module and shared)."""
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

from analysis import discharge, fractional, io, paper, pipeline, scenario  # noqa: E402
from analysis import pea_silo as ps  # noqa: E402
from analysis.figures import pea_silo as ps_figures  # noqa: E402
from silolib import materials  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib.params import RunSettings, params_for_level  # noqa: E402
from silolib.params.pea_silo import LEVELS, PeaSiloParams  # noqa: E402
from silolib.tables import read_table  # noqa: E402


# ---- parameters ----------------------------------------------------------------------
def test_defaults_valid_and_levels_build():
    p = PeaSiloParams()
    assert p.outlet_width_m < p.silo_width_m
    for level in ("smoke", "quick", "full"):
        q = params_for_level("pea_silo", level)
        assert isinstance(q, PeaSiloParams)
        assert {"settle_time_s", "max_discharge_time_s", "blocked_window_s"} <= set(LEVELS[level]["run"])


@pytest.mark.parametrize("bad, field", [
    (dict(outlet_width_m=0.08), "outlet_width_m"),          # outlet >= width
    (dict(outlet_width_m=0.073), "outlet_width_m"),
    (dict(grain_diameter_m=float("nan")), "grain_diameter_m"),
    (dict(grain_diameter_m=-0.0075), "grain_diameter_m"),
    (dict(bed_height_m=0.45), "bed_height_m"),              # bed above the silo
    (dict(bed_height_m=0.05), "bed_height_m"),              # bed inside the hopper
    (dict(silo_depth_m=0.005), "silo_depth_m"),             # thinner than a grain
    (dict(capillary_model="Willet_analytic"), "capillary_model"),   # misspelt model: silent 0 in YADE
    (dict(friction_wall=-0.1), "friction_wall"),
])
def test_bad_parameters_are_refused_naming_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        PeaSiloParams(**bad)


def test_misspelt_key_is_refused_with_a_hint():
    with pytest.raises(ValueError, match="did you mean 'friction_wall'"):
        PeaSiloParams.from_table_row({"fricton_wall": "0.3"})


def test_state_id_changes_with_physics_only():
    a, b = PeaSiloParams(), PeaSiloParams(seed=2)
    assert a.state_id != b.state_id
    assert a.state_id == PeaSiloParams().state_id
    # the "only" half: the quick and full levels differ in every run setting (settle
    # time, discharge cap, blocked window); with the same physics they are the same state
    quick, full = LEVELS["quick"]["run"], LEVELS["full"]["run"]
    assert set(quick) == set(full) and all(quick[k] != full[k] for k in quick)
    same_physics = params_for_level("pea_silo", "quick", {"timestep_fraction": 0.2})
    assert same_physics.state_id == params_for_level("pea_silo", "full").state_id
    # a run setting is no physics parameter: it cannot enter state_id, and passing it
    # as one is refused
    fields = set(PeaSiloParams.field_names())
    assert not fields & set(quick) and not fields & {f.name for f in dataclasses.fields(RunSettings)}
    with pytest.raises(ValueError, match="blocked_window_s"):
        params_for_level("pea_silo", "quick", {"blocked_window_s": 0.5})


def test_cross_section_matches_geometry():
    p = PeaSiloParams()
    hh = p.hopper_height_m
    assert p.bed_cross_section_m2(hh) == pytest.approx(0.5 * (p.outlet_width_m + p.silo_width_m) * hh)
    assert p.bed_cross_section_m2(0.21) == pytest.approx(0.5 * (0.0425 + 0.073) * 0.1 + 0.11 * 0.073)


@pytest.mark.parametrize("table", [os.path.join(ROOT, "yade_scripts", "tables", name) for name in
                                   ("pea_silo.capillary_threshold.table", "pea_silo.smoke.table", "pea_silo.quick.table",
                                    "pea_silo.full.table")])
def test_tables_have_only_known_columns_and_valid_rows(table):
    header, rows, _ = read_table(table)
    assert "description" in header and "level" in header and not any(h.startswith("!") for h in header)
    for row in rows:
        params = {k: v for k, v in row.items() if k not in ("description", "level")}
        params_for_level("pea_silo", row["level"], params)   # raises on a bad column/value


def test_capillary_table_covers_cases_and_seeds():
    _, rows, _ = read_table(os.path.join(ROOT, "yade_scripts", "tables", "pea_silo.quick.table"))
    by_c = {}
    for r in rows:
        by_c.setdefault(float(r["cohesion_over_cmax"]), set()).add(int(r["seed"]))
        assert float(r["bed_height_m"]) == (0.21 if float(r["cohesion_over_cmax"]) == 0 else 0.23)
    assert {0.0, 0.1, 0.25, 1.0} <= set(by_c)   # the paper's cases (+ our threshold rows)
    assert all(len(s) >= 3 for s in by_c.values())


# ---- Rumpf mapping -------------------------------------------------------------------
def test_rumpf_bridge_force_hand_value():
    # c_max = 10.6 kPa, d = 7.5 mm, porosity 0.4: F = c d^2 eps/(1 - eps) = 0.3975 N
    F = materials.rumpf_bridge_force(10600.0, 0.0075, 0.4)
    assert F == pytest.approx(10600 * 0.0075 ** 2 * 0.4 / 0.6, rel=1e-12)
    assert F == pytest.approx(0.3975, rel=1e-4)


def test_rumpf_round_trip_and_general_form():
    F = materials.rumpf_bridge_force(2650.0, 0.0075, 0.4)
    assert materials.rumpf_cohesion(F, 0.0075, 0.4) == pytest.approx(2650.0)
    # general form with k*eps = pi equals the default form
    assert materials.rumpf_bridge_force(2650.0, 0.0075, 0.4, coordination=math.pi / 0.4) == pytest.approx(F)
    assert materials.rumpf_bridge_force(0.0, 0.0075, 0.4) == 0.0


@pytest.mark.parametrize("bad, name", [(dict(porosity=0.0), "porosity"), (dict(porosity=1.0), "porosity"),
                                       (dict(cohesion_Pa=-1.0), "cohesion_Pa"),
                                       (dict(cohesion_Pa=float("nan")), "cohesion_Pa")])
def test_rumpf_refuses_bad_input(bad, name):
    kw = dict(cohesion_Pa=1000.0, diameter_m=0.0075, porosity=0.4)
    kw.update(bad)
    with pytest.raises(ValueError, match=f"^{name}: "):
        materials.rumpf_bridge_force(**kw)


def test_surface_tension_reproduces_willett_peak_force():
    # Willett_analytic at zero gap: F = 2 pi R gamma cos(theta)
    F = materials.rumpf_bridge_force(0.25 * 10600.0, 0.0075, 0.4)
    gamma = materials.surface_tension_for_force(F, 0.00375, 20.0)
    assert materials.capillary_peak_force(0.00375, gamma, 20.0) == pytest.approx(F, rel=1e-12)
    # water on 2 mm spheres, as measured by a pull test of YADE's Willett_analytic bridge: 8.49e-4 N
    assert materials.capillary_peak_force(0.002, 0.072, 20.0) == pytest.approx(8.49e-4, rel=2e-3)


# ---- analysis on synthetic data ------------------------------------------------------
def _linear_exits(bed_mass, T, n=600, t_open=0.3):
    t = t_open + np.linspace(0, T, n + 1)[1:]
    return t, np.full(n, bed_mass / n), t_open


def test_emptying_time_and_height_on_linear_discharge():
    p = PeaSiloParams()
    t_exit, m_exit, t_open = _linear_exits(0.2, 0.9)
    t, m = ps.discharge_curve(t_exit, m_exit, t_open, 0.9, n=901)
    te, me = discharge.cumulative_discharge(t_exit, m_exit, t_open)
    assert discharge.emptying_time(te, me, 0.2) == pytest.approx(0.99 * 0.9, abs=2e-3)
    h = ps.bed_height(m, 0.2, p.bed_height_m, p.bed_cross_section_m2)
    assert h[0] == pytest.approx(p.bed_height_m)
    # half the mass gone: A(h) = A0 / 2
    k = np.searchsorted(t, 0.45)
    assert p.bed_cross_section_m2(h[k]) == pytest.approx(0.5 * p.bed_cross_section_m2(), rel=5e-3)
    assert ps.height_emptying_time(t, h, p.bed_height_m) <= 0.9


def test_fit_recovers_known_oscillator():
    t, h = fractional.solve_oscillator(0.8, 1.0, 400, T=1.0, h_bed=0.21)
    fit = ps.fit_record(t, h, "complete", T=1.0)
    assert fit.alpha == pytest.approx(0.8, abs=0.01)
    assert fit.lam == pytest.approx(1.0, abs=0.05)


def test_record_kind():
    assert ps.record_kind(0.9, False) == "complete"
    assert ps.record_kind(float("nan"), True) == "blocked"
    assert ps.record_kind(None, False) == "truncated"


def test_early_warning_and_hit_table():
    t, h = fractional.solve_oscillator(1.0, 0.0, 400, T=1.0, h_bed=0.23)   # mass flow
    ew = ps.early_warning(t, h, 1.0)
    assert [e["fraction"] for e in ew] == list(ps.EARLY_FRACTIONS)
    assert all(e["regime"] == "mass flow" for e in ew)
    cases = [dict(c_over_cmax=0.1, blocked=False, regime="mass flow", early_warning=ew),
             dict(c_over_cmax=1.0, blocked=True, regime="blockade", early_warning=ew)]
    table = ps.hits_and_misses(cases)
    assert [(r["hits"], r["misses"]) for r in table] == [(1, 1)] * 3
    # a run with no outflow yet is counted apart, not as a hit
    flat = ps.early_warning(np.linspace(0, 1, 50), np.full(50, 0.23), 1.0)
    assert all(e["regime"] == "blockade" and e["note"] for e in flat)
    table = ps.hits_and_misses([dict(c_over_cmax=1.0, blocked=True, regime=None, early_warning=flat)])
    assert [(r["hits"], r["misses"], r["no_outflow_yet"]) for r in table] == [(0, 0, 1)] * 3


def test_beverloo_slot():
    W = discharge.beverloo_slot_flow_rate(800.0, 0.0425, 0.03, 0.0075, C=1.0, k=1.5)
    assert W == pytest.approx(800 * math.sqrt(GRAVITY) * (0.0425 - 0.01125) ** 1.5 * 0.03)
    C = discharge.beverloo_slot_discharge_coefficient(0.88, 0.013805, 0.0425, 0.0075)
    # the implied C empties the bed in 0.88 s
    assert 800 * 0.013805 * 0.03 / discharge.beverloo_slot_flow_rate(800.0, 0.0425, 0.03, 0.0075, C=C) \
        == pytest.approx(0.88)
    assert discharge.beverloo_slot_flow_rate(800.0, 0.01, 0.03, 0.0075) == 0.0


def test_outcome_separates_arch_from_wall_holdup():
    assert ps.outcome("complete", 0.0) == "emptied"
    assert ps.outcome("blocked", 0.02) == "emptied_holdup"     # wet grains stuck to the walls
    assert ps.outcome("blocked", 0.5) == "blocked"             # an arch
    assert ps.outcome("truncated", 0.3) == "truncated"


def test_yade_viscel_rolling_resistance_is_viscous():
    """The pea scene's rolling_damping_m_s docstring relies on this: YADE 2023.02a's
    ViscElMat mRtype=1 torque is -mR |F_n| (w_1 - w_2) (its relAngVel.normalized() result
    is discarded), i.e. proportional to the spin rate, not the constant-magnitude
    Coulomb torque of Zhou et al. (1999) eq. 3.  If YADE fixes it, this fails and the
    parameter's meaning (and docs/pea_silo.md) must change."""
    m_r = 1e-3
    out = subprocess.run([os.path.join(ROOT, "yade_scripts", "yade_noserver"), "-n", "-x",
                          os.path.join(ROOT, "tests", "probe_viscel_rolling.py"), str(m_r)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [[float(v) for v in line.split()[1:]] for line in out.stdout.splitlines()
            if line.startswith("PROBE")]
    assert len(rows) == 3
    for w, fn, tx in rows:
        assert fn > 0.1
        assert tx == pytest.approx(-m_r * fn * w, rel=1e-6)   # viscous: grows with w


def test_blockade_threshold_bracket_on_synthetic_cases():
    def case(c, t, blocked):
        return dict(c_over_cmax=c, emptying_time_s=t, blocked=blocked, record="complete" if t else "blocked",
                    record_length_s=t or 1.0, alpha=None, lam=None, beverloo_C=None)
    cases = [case(0, 0.4, False), case(0.04, 0.9, False), case(0.04, 0.8, False),
             case(0.07, 1.5, False), case(0.07, None, True),       # mixed: inside the bracket
             case(0.08, None, True), case(0.1, None, True), case(1.0, None, True)]
    assert ps.blockade_threshold(cases) == (0.04, 0.08)
    assert ps.blockade_threshold([case(0, 0.4, False)]) == (0.0, None)
    assert ps.blockade_threshold([case(0.1, None, True)]) == (None, 0.1)
    assert ps.blockade_threshold([]) is None
    rows = ps.report_rows(cases)
    paper.check_rows(rows, "test")
    thr = [r for r in rows if r["headline"] == "blockade_threshold"]
    assert len(thr) == 1 and thr[0]["verdict"] == "not reproduced" and "0.04 and 0.08" in thr[0]["ours"]
    assert thr[0]["difference"] == pytest.approx(0.06 - 0.25)        # the middle of (0.04, 0.08] to 0.25
    cmax = [r for r in rows if r["headline"] == "blockade_at_cmax"]
    assert len(cmax) == 1 and cmax[0]["verdict"] == "reproduced"
    # a bracket inside the paper's: 0.25 empties, 0.5 mixed, c_max blocks -> reproduced
    inside = [case(0, 0.4, False), case(0.25, 20.0, False), case(0.5, None, True), case(0.5, 30.0, False),
              case(1.0, None, True)]
    thr = [r for r in ps.report_rows(inside) if r["headline"] == "blockade_threshold"]
    assert thr[0]["verdict"] == "reproduced" and thr[0]["ours"] == "between 0.25 and 1 c_max"
    # our bracket touching the paper's lower end (every seed blocks at 0.25) is not the paper's
    touching = [case(0, 0.4, False), case(0.1, 3.0, False), case(0.25, None, True), case(1.0, None, True)]
    thr = [r for r in ps.report_rows(touching) if r["headline"] == "blockade_threshold"]
    assert thr[0]["verdict"] == "not reproduced"


# ---- the scenario interface and the paper values -------------------------------------
def test_module_implements_the_scenario_interface():
    assert scenario.check_module(ps, "pea_silo") is ps
    assert scenario.analysis_module("pea_silo") is ps
    assert [h.key for h in ps.HEADLINES] == ["emptying_time_s", "flow_rate_kg_per_s", "alpha"]
    assert all(h.in_max for h in ps.HEADLINES)
    # the analysis module does not import its figures (figures import analysis, never back)
    src = open(ps.__file__).read()
    assert "figures" not in "".join(line for line in src.splitlines() if "import" in line)


def test_every_paper_entry_names_its_source_in_seed_000():
    seed = glob.glob("/work/shared/seeds/000_*.txt")
    text = open(seed[0]).read() if seed else ""
    for key, entry in ps.PAPER.items():
        assert isinstance(entry, (paper.PaperValue, paper.PaperRange, paper.PaperClaim)), key
        assert entry.source.startswith("seed 000, Sec. "), key
        if text and isinstance(entry, paper.PaperValue):
            # the stated number is in the seed's text (decimal comma or point)
            shown = f"{entry.value:g}"
            assert shown in text or shown.replace(".", ",") in text, (key, shown)
    assert ps.PAPER["T_d"].uncertainty == 0.04          # the paper's own ±, not a band of ours
    assert ps.PAPER["T_d"].value == 0.88
    assert [c for c, _ in ps.PAPER_WET_CASES] == [0.1, 0.25] and ps.C_MAX == 1.0
    assert (ps.PAPER["blockade_bracket"].lo, ps.PAPER["blockade_bracket"].hi) == (0.25, 1.0)
    for key in ("T_at_0.1_cmax", "T_at_0.25_cmax", "alpha_blockade", "lambda_blockade"):
        assert ps.PAPER[key].relative_band <= paper.MAX_PLAIN_RELATIVE_TOLERANCE and ps.PAPER[key].reason


def _dry_case(T, alpha=0.95, lam=0.0, seed=1):
    return dict(c_over_cmax=0.0, seed=seed, emptying_time_s=T, blocked=False, record="complete",
                record_length_s=T, alpha=alpha, lam=lam, beverloo_C=None, regime="mass flow", early_warning=[])


@pytest.mark.parametrize("T, verdict", [(0.90, "reproduced"), (0.84, "reproduced"), (0.83, "not reproduced"),
                                        (0.95, "not reproduced")])
def test_dry_emptying_time_uses_the_papers_uncertainty(T, verdict):
    # 0.95 s lies inside the former ±10 % band (0.792–0.968 s) but outside 0.88 ± 0.04 s
    rows = ps.report_rows([_dry_case(T)])
    (td,) = [r for r in rows if r["headline"] == "dry_emptying_time"]
    assert td["verdict"] == verdict
    assert td["tolerance"] == "±0.04 s (paper's uncertainty)" and td["source"].startswith("seed 000")


def test_alpha_lambda_rows_follow_the_declared_tolerances():
    rows = {r["headline"]: r for r in ps.report_rows([_dry_case(0.9, alpha=0.91), _dry_case(0.9, alpha=0.93, seed=2)])}
    assert rows["alpha_lambda_c0"]["verdict"] == "reproduced"              # mean α 0.92 ≥ 1 − 0.1
    rows = {r["headline"]: r for r in ps.report_rows([_dry_case(0.9, alpha=0.72)])}
    assert rows["alpha_lambda_c0"]["verdict"] == "not reproduced"
    blocked = dict(_dry_case(None, alpha=0.62, lam=2.4), c_over_cmax=1.0, blocked=True, record="blocked")
    rows = {r["headline"]: r for r in ps.report_rows([blocked])}
    assert rows["alpha_c1"]["verdict"] == "reproduced" and rows["lambda_c1"]["verdict"] == "reproduced"
    blocked.update(lam=2.1 + 1.5 * ps.LAMBDA_TOLERANCE)
    rows = {r["headline"]: r for r in ps.report_rows([blocked])}
    assert rows["lambda_c1"]["verdict"] == "not reproduced"
    wet = dict(_dry_case(None, alpha=0.8, lam=0.6), c_over_cmax=0.1, blocked=False, record="truncated",
               record_length_s=6.0)
    rows = {r["headline"]: r for r in ps.report_rows([wet])}
    assert rows["alpha_lambda_c0.1"]["verdict"] == "reproduced"
    assert rows["blockade_threshold"]["verdict"] == "not reproduced" and "not bracketed" in rows["blockade_threshold"]["ours"]
    assert rows["emptying_time_c0.1"]["verdict"] == "not reproduced" and rows["emptying_time_c0.1"]["ours"] \
        == "none emptied; 0/1 blocked; 1 still flowing at the cap 6.0 s"


def test_wet_emptying_time_band():
    def wet(T):
        return dict(_dry_case(T), c_over_cmax=0.25)
    for T, verdict in ((31.31 * 1.2, "reproduced"), (31.31 * 1.3, "not reproduced"), (31.31 * 0.7, "not reproduced")):
        (r,) = [r for r in ps.report_rows([wet(T)]) if r["headline"] == "emptying_time_c0.25"]
        assert r["verdict"] == verdict, T


# ---- one real smoke run (made once, shared by the tests below) ------------------------
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The default pea smoke run (dry, 0.15 m bed), then the pipeline over its results folder."""
    out = tmp_path_factory.mktemp("pea_smoke")
    cmd = [os.path.join(ROOT, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(ROOT, "yade_scripts", "pea_silo.py"), "--level", "smoke", "--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    files = glob.glob(str(out / "pea_silo" / "runs" / "*.h5"))
    assert len(files) == 1
    rec = io.read_run(files[0], scenario="pea_silo")
    summary = pipeline.analyze_scenario(str(out), "pea_silo")
    return dict(out=out, rec=rec, summary=summary)


def test_smoke_run_file(smoke):
    rec = smoke["rec"]
    assert rec.completed and rec.settings["level"] == "smoke"
    assert rec.state_id == params_for_level("pea_silo", "smoke").state_id
    for name in ("exit_time", "exit_cross_time", "exit_mass", "arch_ids", "final_positions",
                 "initial_positions", "initial_radii"):
        assert name in rec.fields
    assert rec.attrs["bed_mass_kg"] > 0 and rec.attrs["n_grains_bed"] > 100


def test_smoke_grain_and_mass_balance_close_exactly(smoke):
    """Independent of the scene's own balance counter: the per-grain records (one exit
    record per grain out, one radius per bed grain at opening) must close against the
    created count and the bed mass."""
    rec = smoke["rec"]
    a, f = rec.attrs, rec.fields
    bal = a["grain_balance"] if isinstance(a["grain_balance"], dict) else json.loads(a["grain_balance"])
    n_out = len(f["exit_mass"].data)
    assert len(f["exit_cross_time"].data) == n_out == bal["discharged"]
    n_bed = len(f["initial_radii"].data)
    assert n_bed == a["n_grains_bed"] == n_out + bal["in_scene"]                     # exact counts
    assert bal["created"] == n_bed + bal["removed"] and bal["left_uncounted"] == 0
    masses = rec.params["grain_density_kg_m3"] * 4 / 3 * np.pi * np.asarray(f["initial_radii"].data) ** 3
    assert a["bed_mass_kg"] == pytest.approx(masses.sum(), rel=1e-12)               # float round-off only
    # every exit mass is the mass of one bed grain (each used once), and what is left is
    # the mass of the grains still in the scene
    pool = sorted(masses)
    for m in sorted(f["exit_mass"].data):
        k = int(np.searchsorted(pool, m * (1 - 1e-12)))
        assert k < len(pool) and pool[k] == pytest.approx(m, rel=1e-12)
        pool.pop(k)
    assert a["bed_mass_kg"] - np.sum(f["exit_mass"].data) == pytest.approx(np.sum(pool), rel=1e-9, abs=1e-15)


def test_smoke_dry_flow_rate_in_the_beverloo_slot_band(smoke):
    """W = C ρ_B √g (b − k d)^{3/2} L (slot form, k = 1.5; ρ_B = bed mass / bed volume,
    L = the box depth: the slot spans it).  Tolerance: C in [0.5, 2.5] — Beverloo fits put
    C of order 1; seed 000's experiment implies C = 0.85 in this geometry and our
    wide-outlet DEM C ≈ 1.6 (docs/pea_silo.md).  A factor 5 on the rate: it catches a
    wrong mass, density, depth, outlet width or time unit, not a 10 % change."""
    case = [c for c in smoke["summary"]["cases"] if c["state_id"] == smoke["rec"].state_id][0]
    p = ps.run_params(smoke["rec"])
    assert p.cohesion_over_cmax == 0 and case["outcome"] == "emptied"
    rho_b = smoke["rec"].attrs["bed_mass_kg"] / (p.bed_cross_section_m2() * p.silo_depth_m)
    assert 0.4 * p.grain_density_kg_m3 < rho_b < 0.7 * p.grain_density_kg_m3    # a packed bed
    W1 = discharge.beverloo_slot_flow_rate(rho_b, p.outlet_width_m, p.silo_depth_m, p.grain_diameter_m, C=1.0)
    assert 0.5 <= case["flow_rate_kg_per_s"] / W1 <= 2.5
    # the emptying time is consistent with that rate (mass flow: T_d ≈ 0.99 M / W within 30 %)
    assert case["emptying_time_s"] == pytest.approx(0.99 * smoke["rec"].attrs["bed_mass_kg"]
                                                    / case["flow_rate_kg_per_s"], rel=0.3)


def test_smoke_summary_report_and_figures(smoke):
    s, out = smoke["summary"], smoke["out"]
    assert os.path.exists(io.summary_path(str(out), "pea_silo"))
    assert s["level"] == "smoke" and s["n_runs"] == 1
    assert s["dry_emptying_time_s"] is not None and 0.1 < s["dry_emptying_time_s"] < 2.0
    case = s["cases"][0]
    assert set(ps.CASE_KEYS) <= set(case)
    assert s["cpu_time_s"] > 0 and s["particle_steps_per_s"] > 0
    assert [h["key"] for h in s["headlines"]] == [h.key for h in ps.HEADLINES]
    for f in s["figures"]:
        assert os.path.exists(out / f)
    assert {"pea_silo/figures/pea_silo_height.png", "pea_silo/figures/pea_silo_alpha_lambda.png"} <= set(s["figures"])
    paper.check_rows(s["report"], "smoke summary")
    by = {r["headline"]: r for r in s["report"]}
    assert by["dry_emptying_time"]["tolerance"] == "±0.04 s (paper's uncertainty)"
    assert all(r["source"].startswith("seed 000") for r in s["report"] if r["verdict"] != "no paper value")
    # the analysis of one run is one flat JSON-safe dict with the headline keys
    one = ps.analyze_run(smoke["rec"])
    json.dumps(one)
    assert {h.key for h in ps.HEADLINES} <= set(one)
    assert all(not isinstance(v, (tuple, np.ndarray)) for v in one.values())
    # the height figure's CSV holds the DEM record and the fitted curve of the run
    d = io.read_csv(str(out / "pea_silo" / "figures" / "pea_silo_height.csv"))
    assert set(np.unique(d["kind"])) == {0.0, 1.0}
    assert ps_figures.PANEL_CASES == (0.0, 0.1, 0.25, 1.0)
