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


# ---- issue 17: readings, free surface, Beverloo with the hopper, early warning -----------
def test_bed_datum_gate_and_box_parameters():
    p = PeaSiloParams()
    assert p.bed_top_m == p.bed_height_m == 0.21 and p.gate_travel_time_s == 0.0
    top = PeaSiloParams(bed_datum="hopper_top")
    assert top.bed_top_m == pytest.approx(0.21 + 0.1)                     # H2 - H3 = 0.1 m of hopper
    assert top.bed_cross_section_m2() == pytest.approx(p.bed_cross_section_m2() + 0.1 * 0.073)
    slide = PeaSiloParams(gate="sliding", gate_speed_m_s=0.25)
    assert slide.gate_travel_time_s == pytest.approx(0.0425 / 0.25)
    assert p.hopper_half_angle_deg == pytest.approx(math.degrees(math.atan2(0.5 * (0.073 - 0.0425), 0.1)))
    # the new parameters keep the identity of every earlier run at their legacy values
    assert PeaSiloParams(bed_datum="outlet_plane", gate="instant", front_back_bridges=True,
                         bridge_surface_tension_N_per_m=0.0).state_id == p.state_id
    assert top.state_id != p.state_id and slide.state_id != p.state_id


@pytest.mark.parametrize("bad, field", [
    (dict(gate="sliding", gate_speed_m_s=0.0), "gate_speed_m_s"),       # a gate that never opens
    (dict(gate="sliding", gate_speed_m_s=-0.2), "gate_speed_m_s"),
    (dict(gate_speed_m_s=0.5), "gate_speed_m_s"),                       # a speed without a sliding gate
    (dict(gate="trapdoor"), "gate"),
    (dict(bed_datum="hopper_top", bed_height_m=0.3), "bed_height_m"),   # 0.4 m above the outlet: over the top
    (dict(front_back_bridges=False), "front_back_bridges"),             # dry: no bridges to remove
    (dict(bridge_surface_tension_N_per_m=1.0), "bridge_surface_tension_N_per_m"),
])
def test_new_parameters_refuse_bad_values(bad, field):
    with pytest.raises(ValueError, match=f"^{field}: "):
        PeaSiloParams(**bad)


def test_run_options_refuse_a_window_longer_than_the_run():
    from silolib.params.pea_silo import check_run_options
    ok = dict(settle_time_s=0.4, max_discharge_time_s=40.0, blocked_window_s=2.0)
    assert check_run_options(ok) is ok
    with pytest.raises(ValueError, match="^blocked_window_s: 50"):
        check_run_options(dict(ok, blocked_window_s=50.0))
    with pytest.raises(ValueError, match="^max_discharge_time_s: "):
        check_run_options(dict(ok, max_discharge_time_s=0.0))
    for spec in LEVELS.values():                       # every level's rules describe a discharge
        check_run_options(spec["run"])
    ref = LEVELS["reference"]["run"]
    assert ref["blocked_window_s"] >= 2.0 and ref["max_discharge_time_s"] >= 40.0   # issue 17's rules


def test_reference_level_has_the_quick_physics():
    assert params_for_level("pea_silo", "reference").state_id == params_for_level("pea_silo", "quick").state_id


def test_free_surface_profile_known_answer():
    edges = np.array([0.0, 0.01, 0.02, 0.03])
    x = np.array([0.001, 0.002, 0.003, 0.004, 0.015, 0.03])     # 4 grains in bin 0, 1 in bin 1, 1 on the last edge
    z = np.array([0.10, 0.20, 0.21, 0.90, 0.05, 0.07])           # 0.90: one grain thrown above the surface
    prof = ps.free_surface_profile(x, z, edges, top_k=3)
    assert prof[0] == pytest.approx(0.21)          # median of the three highest tops (0.20, 0.21, 0.90)
    assert prof[1] == pytest.approx(0.05) and prof[2] == pytest.approx(0.07)
    empty = ps.free_surface_profile(np.array([0.005]), np.array([0.1]), edges, top_k=3)
    assert empty[0] == pytest.approx(0.1) and np.isnan(empty[1]) and np.isnan(empty[2])
    assert ps.free_surface_height(prof) == pytest.approx((0.21 + 0.05 + 0.07) / 3)
    assert ps.free_surface_height(empty) == pytest.approx(0.1)       # empty bins left out
    assert ps.free_surface_height(np.full((2, 3), np.nan)).tolist() == [0.0, 0.0]   # an empty silo
    with pytest.raises(ValueError, match="^z_top: "):
        ps.free_surface_profile(x, z[:-1], edges)
    with pytest.raises(ValueError, match="^edges: "):
        ps.free_surface_profile(x, z, edges[::-1])
    with pytest.raises(ValueError, match="^top_k: "):
        ps.free_surface_profile(x, z, edges, top_k=0)


def test_sampled_record_since_the_opening():
    t, v = ps.sampled_record_since([0.0, 0.1, 0.2, 0.3], [5.0, 4.0, 3.0, 2.0], t_open=0.15)
    assert t.tolist() == pytest.approx([0.0, 0.05, 0.15]) and v.tolist() == [4.0, 3.0, 2.0]
    with pytest.raises(ValueError, match="^t_samples: "):
        ps.sampled_record_since([0.2, 0.3], [1.0, 1.0], t_open=0.1)


def test_free_surface_fit_of_a_linear_drop_gives_alpha_one():
    """A constant-rate fall of the free surface is the oscillator's mass-flow limit
    (α = 1, λ = 0: h = h_bed (1 - t/T)); sampled every 5 ms as the scene does."""
    t = np.arange(0.0, 0.5001, 0.005)
    h = 0.21 * (1 - t / 0.5)
    fit = ps.fit_on_grid(t, h, 0.5)
    assert fit.alpha == pytest.approx(1.0, abs=0.01) and fit.lam == pytest.approx(0.0, abs=0.05)
    assert ps.fit_on_grid(t, h, None) is None and ps.fit_on_grid(t[:3], h[:3], 0.5) is None


def test_rose_tanaka_factor_known_answers():
    assert ps.rose_tanaka_hopper_factor(45.0, 45.0) == pytest.approx(1.0)        # θ = 90° - β_d: continuous
    assert ps.rose_tanaka_hopper_factor(60.0, 45.0) == 1.0                       # flatter than the stagnant zone
    th = PeaSiloParams().hopper_half_angle_deg                                   # 8.67°
    assert ps.rose_tanaka_hopper_factor(th, 45.0) == pytest.approx(math.tan(math.radians(th)) ** -0.35)
    assert ps.rose_tanaka_hopper_factor(th, 45.0) == pytest.approx(1.9313, abs=1e-4)
    assert ps.rose_tanaka_hopper_factor(th, 60.0) == pytest.approx(1.5935, abs=1e-4)
    for bad, name in (((0.0, 45.0), "hopper_half_angle_deg"), ((10.0, 90.0), "stagnant_zone_angle_deg")):
        with pytest.raises(ValueError, match=f"^{name}: "):
            ps.rose_tanaka_hopper_factor(*bad)


def test_beverloo_hopper_emptying_time_known_answer():
    p = PeaSiloParams()
    A, b, d = p.bed_cross_section_m2(), p.outlet_width_m, p.grain_diameter_m
    T = ps.beverloo_hopper_slot_emptying_time(A, b, d, p.hopper_half_angle_deg, 45.0)
    by_hand = A / (1.0 * 1.9313 * math.sqrt(9.81) * (0.0425 - 1.5 * 0.00664) ** 1.5)
    assert T == pytest.approx(by_hand, rel=1e-4) and T == pytest.approx(0.389, abs=0.002)
    # F = 1 gives the flat slot, whose implied C (analysis.discharge) is the C put in
    T_flat = ps.beverloo_hopper_slot_emptying_time(A, b, d, 60.0, 45.0, C=0.8)
    assert discharge.beverloo_slot_discharge_coefficient(T_flat, A, b, d) == pytest.approx(0.8)
    chk = ps.beverloo_hopper_check(p, {"paper_T_d": 0.88})
    assert chk["hopper_time_range_s"] == pytest.approx([0.389, 0.471], abs=0.002)
    assert chk["implied"]["paper_T_d"]["C_flat_slot"] == pytest.approx(0.853, abs=0.002)
    with pytest.raises(ValueError, match="^slot_width_m: "):
        ps.beverloo_hopper_slot_emptying_time(A, 0.005, d, 8.7, 45.0)


@pytest.mark.parametrize("k, n, cp, wilson", [
    (0, 10, (0.0, 0.3085), (0.0, 0.2775)),
    (5, 10, (0.1871, 0.8129), (0.2366, 0.7634)),
    (10, 10, (0.6915, 1.0), (0.7225, 1.0)),
])
def test_binomial_intervals_known_answers(k, n, cp, wilson):
    assert ps.clopper_pearson_interval(k, n) == pytest.approx(list(cp), abs=1e-4)
    assert ps.wilson_interval(k, n) == pytest.approx(list(wilson), abs=1e-4)


def test_binomial_intervals_refuse_bad_counts():
    with pytest.raises(ValueError, match="^n: "):
        ps.clopper_pearson_interval(3, 0)
    with pytest.raises(ValueError, match="^n: "):
        ps.wilson_interval(11, 10)
    with pytest.raises(ValueError, match="^k: "):
        ps.clopper_pearson_interval(2.5, 10)


def test_mcnemar_exact_known_answers():
    assert ps.mcnemar_exact_p(0, 5) == pytest.approx(2 / 32)
    assert ps.mcnemar_exact_p(3, 3) == 1.0 and ps.mcnemar_exact_p(0, 0) == 1.0
    assert ps.mcnemar_exact_p(1, 9) == pytest.approx(2 * 11 / 1024)


def _record(seed, blocked, score, rate_drop=0.5, no_outflow=False):
    feats = dict(outflow_kg=0.0 if no_outflow else 0.1, rate_drop=rate_drop, alpha=1 - score, lam=score,
                 proximity=score, no_outflow=no_outflow)
    return dict(seed=seed, blocked=blocked, c_over_cmax=0.07,
                features={(h, f): feats for h in ps.EARLY_HEIGHTS for f in ps.EARLY_WINDOW_FRACTIONS})


def test_early_warning_test_finds_a_separating_rule_and_scores_it_held_out():
    rng = np.random.default_rng(3)
    recs = []
    for seed in range(1, 7):
        for j in range(4):
            blocked = j % 2 == 0
            # the fit separates the outcomes; the flow-rate drop carries no information
            recs.append(_record(seed, blocked, (0.9 if blocked else 0.2) + 0.05 * rng.standard_normal(),
                                rate_drop=rng.uniform()))
    ew = ps.early_warning_test(recs)
    assert ew["n_train"] == ew["n_test"] == 12 and ew["train_seeds"] == [1, 2, 3]
    assert ew["hit_rate"] == 1.0 and ew["false_alarm_rate"] == 0.0 and ew["accuracy"] == 1.0
    assert ew["baseline_hit_rates"]["always_no_blockade"] == 0.0
    assert ew["baseline_accuracy"]["always_no_blockade"] == 0.5
    assert ew["ci95"] == pytest.approx(ps.clopper_pearson_interval(6, 6))
    assert 0.2 < ew["rule"]["threshold"] < 0.9
    assert ew["against_baselines"]["always_no_blockade"]["mcnemar_p"] == pytest.approx(2 / 64)
    assert ew["skill"] is (ew["against_baselines"]["flow_rate_drop"]["mcnemar_p"] < 0.05)
    # the per-record output is the same test, record by record
    held = [r for r in ew["records"] if r["split"] == "test"]
    assert len(ew["records"]) == 24 and len(held) == 12 and {r["seed"] for r in held} == {4, 5, 6}
    assert sum(r["rule_predicts_blocked"] and r["blocked"] for r in held) == ew["test_counts"]["hits"]
    assert sum(r["rule_predicts_blocked"] and not r["blocked"] for r in held) == ew["test_counts"]["false_alarms"]
    assert all(r["rule_predicts_blocked"] == (r["rule_score"] > ew["rule"]["threshold"]) for r in ew["records"])
    drop = ew["baselines"]["flow_rate_drop"]
    assert sum(r["rate_drop_predicts_blocked"] and r["blocked"] for r in held) == drop["hits"]


def test_early_warning_without_information_shows_no_skill():
    rng = np.random.default_rng(7)
    recs = [_record(seed, bool(rng.uniform() < 0.4), rng.uniform(), rate_drop=rng.uniform())
            for seed in range(1, 7) for _ in range(4)]
    ew = ps.early_warning_test(recs)
    assert ew["skill"] is False and ew["verdict"].startswith("no skill shown")


def test_early_warning_split_needs_ten_records_each_side():
    recs = [_record(seed, seed % 2 == 0, 0.5) for seed in range(1, 7) for _ in range(3)]   # 9 / 9
    with pytest.raises(ValueError, match="^split: 9 training and 9 held-out"):
        ps.early_warning_test(recs)
    with pytest.raises(ValueError, match="^split: "):
        ps.split_by_seed(recs[:12])


def test_early_window_features_and_a_window_longer_than_the_run():
    t = np.linspace(0.0, 1.0, 401)
    m = np.clip(0.4 * (t - 0.02), 0.0, None)             # 0.4 kg/s after 20 ms
    h = 0.23 * (1 - m / 0.4)
    f = ps.early_window_features(t, h, m, 0.2, dry_rate_kg_per_s=0.8)
    assert f["outflow_kg"] == pytest.approx(0.4 * 0.18) and f["rate_drop"] == pytest.approx(1 - 0.072 / 0.2 / 0.8)
    assert f["no_outflow"] is False and f["alpha"] is not None
    flat = ps.early_window_features(t, np.full_like(t, 0.23), np.zeros_like(t), 0.2, 0.8)
    assert flat["no_outflow"] and ps.rule_score(flat, "proximity") == math.inf
    with pytest.raises(ValueError, match="^window: 2 s is longer than the run's record"):
        ps.early_window_features(t, h, m, 2.0, 0.8)
    with pytest.raises(ValueError, match="^window: "):
        ps.early_window_features(t, h, m, 0.3, 0.8, t_record_s=0.25)


def test_best_threshold_separates_and_nan_predicts_no_blockade():
    th, n = ps.best_threshold([0.1, 0.2, 0.8, 0.9, float("nan")], [False, False, True, True, False])
    assert 0.2 < th < 0.8 and n == 5
    th, n = ps.best_threshold([0.5, 0.5, 0.5], [False, False, False])     # never blocking is best
    assert n == 3


def test_threshold_moved():
    assert ps.threshold_moved((None, 0.1), (0.25, None)) is True          # from <= 0.1 to > 0.25: 2.5x
    assert ps.threshold_moved((0.06, 0.1), (0.07, 0.11)) is False         # every allowed pair within 2x (0.11/0.06)
    assert ps.threshold_moved((0.06, 0.1), (0.1, 0.25)) is None           # allows 1.0x to 4.2x: not decided
    assert ps.threshold_moved((0.06, 0.075), (0.15, 0.25)) is True        # at least 0.15/0.075 = 2x
    assert ps.threshold_moved((0.06, 0.075), (0.1, 0.15)) is None         # 1.33x to 2.5x
    assert ps.threshold_moved((0.1, 0.2), (0.02, 0.04)) is True           # a move down counts too
    assert ps.threshold_moved((None, 0.1), (0.1, None)) is None           # not bracketed enough to say
    assert ps.threshold_moved(None, (0.1, 0.25)) is None


def _reading_case(datum, gate, speed, seed, T99, Tlast, a_fs, a_m):
    rb = {tdef: dict(emptying_time_s=T, free_surface_alpha=a_fs, free_surface_alpha_se=0.01, free_surface_lam=0.0,
                     free_surface_lam_se=0.0, mass_alpha=a_m, mass_alpha_se=0.02, mass_lam=0.0, mass_lam_se=0.0)
          for tdef, T in (("mass_99", T99), ("last_grain", Tlast))}
    variant = [[k, v] for k, v, d in (("bed_datum", datum, "outlet_plane"), ("gate", gate, "instant"),
                                      ("gate_speed_m_s", speed, 0.3)) if v != d]
    return dict(c_over_cmax=0.0, seed=seed, bed_datum=datum, gate=gate, gate_speed_m_s=speed, variant=variant,
                bed_top_m=0.21, readings_by_time=rb)


def test_dry_readings_side_by_side_and_the_most_likely_row():
    cases = [_reading_case("outlet_plane", "instant", 0.3, s, 0.46 + 0.01 * s, 0.48, 0.8, 0.99) for s in (1, 2)]
    cases += [_reading_case("outlet_plane", "sliding", 0.3, s, 0.55, 0.57 + 0.02 * s, 0.7, 0.9) for s in (1, 2)]
    cases += [_reading_case("hopper_top", "instant", 0.3, 1, 0.7, 0.72, 0.85, 1.0)]
    rd = ps.dry_readings(cases)
    assert len(rd) == 3 * 2
    first = rd[0]
    assert (first["bed_datum"], first["gate"], first["emptying_time_definition"]) == ("outlet_plane", "instant", "mass_99")
    assert first["emptying_time_s"] == pytest.approx(0.475) and first["emptying_time_sd_s"] == pytest.approx(0.01 / math.sqrt(2))
    likely = [e for e in rd if e["most_likely"]]
    assert len(likely) == 1 and likely[0]["gate"] == "sliding" and likely[0]["emptying_time_definition"] == "last_grain"
    assert likely[0]["emptying_time_s"] == pytest.approx(0.60) and likely[0]["alpha_free_surface"] == pytest.approx(0.7)
    rows = {r["headline"]: r for r in ps._reading_rows(rd)}
    assert rows["dry_emptying_time_most_likely"]["ours"].startswith("0.600 s")
    assert rows["dry_emptying_time_most_likely"]["verdict"] == "not reproduced"
    assert "eq. (2)" in rows["dry_emptying_time_most_likely"]["note"]
    assert rows["alpha_lambda_c0_most_likely_mass"]["verdict"] == "reproduced"          # α = 0.9 ≥ 1 - 0.1
    assert rows["alpha_lambda_c0_most_likely_free_surface"]["verdict"] == "not reproduced"
    assert rows["reading_T_hopper_top_instant_mass_99"]["ours"].startswith("0.700 s")
    # without the most likely reading's runs the headline says so
    (r,) = [r for r in ps._reading_rows(ps.dry_readings(cases[:2])) if r["headline"] == "dry_emptying_time_most_likely"]
    assert r["verdict"] == "not resolved at this level"


def test_quick_level_marks_the_wet_rows_unresolved():
    rows = [paper.row("x", ps.PAPER["T_at_0.1_cmax"], 1.0, headline="emptying_time_c0.1"),
            paper.row("y", ps.PAPER["T_d"], 0.9, headline="dry_emptying_time"),
            paper.row("z", ps.PAPER["irregular_alpha_lambda"], "t", holds=True, headline="alpha_lambda_c0.1")]
    out = {r["headline"]: r for r in ps.resolve_at_level(rows, [dict(level="quick")])}
    assert out["emptying_time_c0.1"]["verdict"] == "not resolved at this level"
    assert out["alpha_lambda_c0.1"]["verdict_if_resolved"] == "reproduced"
    assert out["dry_emptying_time"]["verdict"] == "reproduced"
    ref = {r["headline"]: r for r in ps.resolve_at_level(rows, [dict(level="reference")])}
    assert ref["emptying_time_c0.1"]["verdict"] == "not reproduced"


def test_variant_of_names_what_differs_from_the_level():
    assert ps.variant_of(params_for_level("pea_silo", "quick", {"seed": 3, "cohesion_over_cmax": 0.1}), "quick") == []
    v = ps.variant_of(params_for_level("pea_silo", "reference", {"gate": "sliding", "gate_speed_m_s": 0.5}), "reference")
    assert v == [["gate", "sliding"], ["gate_speed_m_s", 0.5]]


@pytest.mark.parametrize("table", [os.path.join(ROOT, "yade_scripts", "tables", f"pea_silo.{n}.table")
                                   for n in ("reference", "wet_box", "early_warning")])
def test_issue17_tables_are_valid_and_cover_what_the_issue_asks(table):
    header, rows, _ = read_table(table)
    assert "description" in header and "level" in header
    ids = []
    for r in rows:
        params = {k: v for k, v in r.items() if k not in ("description", "level")}
        ids.append(params_for_level("pea_silo", r["level"], params))
        assert r["level"] == "reference"
    assert len({p.state_id for p in ids}) == len(ids)
    name = os.path.basename(table).split(".")[1]
    if name == "reference":
        dry = [p for p in ids if p.cohesion_over_cmax == 0]
        assert {(p.bed_datum, p.gate) for p in dry} == {("outlet_plane", "instant"), ("outlet_plane", "sliding"),
                                                         ("hopper_top", "instant"), ("hopper_top", "sliding")}
        assert {p.gate_speed_m_s for p in dry if p.gate == "sliding"} == {0.2, 0.3, 0.5}
    if name == "wet_box":
        assert {(p.silo_depth_m, p.front_back_bridges) for p in ids} == {(0.016, True), (0.03, True), (0.016, False)}
        # the issue's points (0.1, 0.25 c_max) in every box; beside them the 16 mm box's bracket rows
        # (0.06, 0.075) and 0.15 c_max in the 30 mm box (whether the threshold moves 2x)
        for box in ((0.016, True), (0.03, True), (0.016, False)):
            assert {p.cohesion_over_cmax for p in ids if (p.silo_depth_m, p.front_back_bridges) == box} >= {0.1, 0.25}
        assert {p.cohesion_over_cmax for p in ids} == {0.06, 0.075, 0.1, 0.15, 0.25}
        assert all(sum(1 for q in ids if (q.silo_depth_m, q.front_back_bridges, q.cohesion_over_cmax)
                       == (p.silo_depth_m, p.front_back_bridges, p.cohesion_over_cmax)) >= 3 for p in ids)
    if name == "early_warning":
        wet = [p for p in ids if p.cohesion_over_cmax > 0]
        assert len(wet) >= 30
        by_c = {}
        for p in wet:
            by_c.setdefault(p.cohesion_over_cmax, set()).add(p.seed)
        assert all(len(s) >= 5 for s in by_c.values())
        assert all(ps.EARLY_WARNING_BAND[0] <= c <= ps.EARLY_WARNING_BAND[1] for c in by_c)


def test_studies_are_declared():
    assert set(ps.STUDIES) == {"wet_box", "early_warning", "calibrated_sweep"}
    for s in ps.STUDIES.values():
        assert s.build is not None and s.report_rows is not None and s.required_keys


# ---- issue 17 through the scene entry point ------------------------------------------
def _scene(out, *sets, level="smoke", timeout=240):
    cmd = [os.path.join(ROOT, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(ROOT, "yade_scripts", "pea_silo.py"), "--level", level, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("sets, name", [
    (("gate=sliding", "gate_speed_m_s=-0.3"), "gate_speed_m_s"),     # a non-positive gate speed
    (("gate=sliding", "gate_speed_m_s=0"), "gate_speed_m_s"),
    (("bed_datum=hopper_top", "bed_height_m=0.35"), "bed_height_m"),
    (("front_back_bridges=False",), "front_back_bridges"),
])
def test_scene_refuses_bad_input_with_one_error_line(tmp_path, sets, name):
    r = _scene(tmp_path, *sets, timeout=60)
    assert r.returncode == 2, r.stderr[-2000:]
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {name}: "), r.stderr[-2000:]
    assert not glob.glob(str(tmp_path / "**" / "*.h5"), recursive=True)


def test_smoke_free_surface_and_emptying_time_readings(smoke):
    rec = smoke["rec"]
    prof = np.asarray(rec.time_series["free_surface_profile"].data)
    edges = rec.attrs["free_surface_bin_edges_m"]
    assert prof.shape == (len(rec.time), ps.FREE_SURFACE_BINS) and len(edges) == ps.FREE_SURFACE_BINS + 1
    case = ps.analyze_run(rec)
    p = ps.run_params(rec)
    t, h = ps.free_surface_of(rec, rec.attrs["outlet_open_time_s"])
    # independent of the sampler: the highest grain top in the bed at the opening is at most
    # the trim height, and the surface lies within two diameters below it
    tops = np.asarray(rec.fields["initial_positions"].data)[:, 2] + np.asarray(rec.fields["initial_radii"].data)
    assert tops.max() <= p.bed_top_m + 1e-9
    assert p.bed_top_m - 2 * p.grain_diameter_m < h[0] <= p.bed_top_m + 1e-9
    assert h[-1] == 0.0                                               # every grain out: nothing seen
    assert case["last_grain_time_s"] >= case["emptying_time_s"] > 0
    # the last grain's crossing is also when the camera sees nothing (h <= 1 % of h_bed)
    assert case["free_surface_emptying_time_s"] == pytest.approx(case["last_grain_time_s"], abs=0.02)
    assert 0.3 < case["alpha_free_surface"] <= 1.0 and case["alpha_free_surface_se"] > 0
    # the walls carry the whole bed at rest: -F_z of every wall over M g is 1 within 3 %
    assert case["walls_total_load_fraction"] == pytest.approx(1.0, abs=0.03)
    assert 0.0 < case["bottom_load_fraction"] < 1.0


def test_smoke_sliding_gate_delays_the_discharge_by_less_than_its_travel(smoke, tmp_path):
    """A gate sliding at 0.3 m/s clears the 42.5 mm slot in 0.142 s: the 99 % time is
    later than with the lid removed at once, by more than 0 and less than that travel
    (from full travel-time lag down to none: the outlet is partly open all along)."""
    r = _scene(tmp_path, "gate=sliding")
    assert r.returncode == 0, r.stderr[-2000:]
    (f,) = glob.glob(str(tmp_path / "pea_silo" / "runs" / "*.h5"))
    rec = io.read_run(f, scenario="pea_silo")
    slide = ps.analyze_run(rec)
    instant = ps.analyze_run(smoke["rec"])
    travel = 0.0425 / 0.3
    assert rec.attrs["gate_travel_time_s"] == pytest.approx(travel)
    assert 0.0 < slide["emptying_time_s"] - instant["emptying_time_s"] < travel
    assert slide["variant"] == [["gate", "sliding"]]
    lid = np.asarray(rec.time_series["force_outlet_lid"].data)[:, 2]
    t = rec.time - rec.attrs["outlet_open_time_s"]
    assert np.all(lid[t > travel + 0.02] == 0.0)                       # the gate is gone once clear


def _synthetic_cases():
    """Six cohesions × 3 seeds; the wet ones arched (one at once, two after some outflow)."""
    cases, pairs = [], []
    t = np.linspace(0.0, 1.0, 40)
    for c in (0.0, 0.06, 0.075, 0.1, 0.25, 1.0):
        for s in (1, 2, 3):
            blocked = c >= 0.06
            case = dict(c_over_cmax=c, seed=s, blocked=blocked, emptying_time_s=None if blocked else 0.5,
                        alpha=None if blocked else 0.8, lam=None if blocked else 0.5, fit_T_s=None,
                        record="blocked" if blocked else "complete", fit_h_bed_m=None, fit_h_plateau_m=None)
            h = 0.2 * np.maximum(1.0 - (s - 1) * 0.3 * t, 0.5) if blocked else 0.2 * (1.0 - t)
            cases.append(case)
            pairs.append((case, dict(t=t, m=t, h=h)))
    return cases, pairs


def test_figures_mark_blocked_runs(tmp_path):
    """The bed-height CSV says which runs arched (the panel labels them), and the emptying-time
    figure counts the blocked runs of every cohesion, close cohesions included."""
    cases, pairs = _synthetic_cases()
    ps_figures.height_panels(str(tmp_path), pairs)
    d = io.read_csv(str(tmp_path / "pea_silo_height.csv"))
    for c_rel in (0.0, 0.1, 0.25, 1.0):
        sel = np.isclose(d["c_over_cmax"], c_rel)
        assert sel.any()
        assert set(np.unique(d["blocked"][sel])) == ({0.0} if c_rel == 0.0 else {1.0})
    ps_figures.alpha_lambda_table(str(tmp_path), cases)
    a = io.read_csv(str(tmp_path / "pea_silo_alpha_lambda.csv"))
    assert list(a["n_blocked"]) == [0, 3, 3, 3, 3, 3]
    assert list(a["n_runs"]) == [3] * 6
    assert (tmp_path / "pea_silo_alpha_lambda.png").stat().st_size > 0


def test_figures_of_runs_that_all_arched_at_once(tmp_path):
    """A study whose every run arched before a grain left (the calibrated sweep) has no
    bed-height record to draw: the CSV round-trips with no rows and the panels are still
    drawn (empty), not an analysis error."""
    ps_figures.height_panels(str(tmp_path), [])
    d = io.read_csv(str(tmp_path / "pea_silo_height.csv"))
    assert set(d) == {"c_over_cmax", "run", "kind", "blocked", "t_star", "h_over_h_bed"}
    assert all(v.shape == (0,) for v in d.values())
    assert (tmp_path / "pea_silo_height.png").stat().st_size > 0


def test_early_warning_study_figure_is_drawn_from_its_csv(tmp_path):
    rng = np.random.default_rng(5)
    recs = [_record(seed, j % 2 == 0, (0.9 if j % 2 == 0 else 0.2) + 0.05 * rng.standard_normal(),
                    rate_drop=rng.uniform(), no_outflow=(seed, j) == (5, 0))
            for seed in range(1, 7) for j in range(4)]
    ew = ps.early_warning_test(recs)
    runs = [dict(c_over_cmax=0.07, seed=s, outcome=o, emptying_time_s=t, record_length_s=L)
            for s, o, t, L in ((1, "blocked", None, 4.0), (2, "emptied", 6.2, 6.2), (3, "truncated", None, 40.0))]
    runs.append(dict(c_over_cmax=0.0, seed=1, outcome="emptied", emptying_time_s=0.46, record_length_s=0.46))
    paths = ps_figures.draw_study("early_warning", str(tmp_path), [], dict(early_warning=ew, runs=runs))
    assert [os.path.basename(p) for p in paths] == ["pea_silo_early_warning_runs.csv",
                                                    "pea_silo_early_warning_scores.csv", "pea_silo_early_warning.png"]
    d = io.read_csv(paths[0])
    assert list(d["seed"]) == [1, 2, 3] and list(d["blocked"]) == [1, 0, 0] and list(d["emptied"]) == [0, 1, 0]
    e = io.read_csv(paths[1])
    assert len(e["seed"]) == 24 and int(e["test"].sum()) == 12
    assert np.isposinf(e["rule_score"][(e["seed"] == 5)]).sum() == 1        # nothing out in the window: +inf kept
    assert os.path.getsize(paths[2]) > 0
    assert ps_figures.draw_study("wet_box", str(tmp_path), [], {}) == []
