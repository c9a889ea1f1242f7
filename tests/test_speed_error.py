"""Speed against error: Pareto front and errors on synthetic data with known answers,
sweep tables (roles, misspelt columns, quick rows = quick level), refusals, figure and
report.  No YADE."""
import glob
import json
import os

import numpy as np
import pytest

from analysis import io, pipeline, report, speed_error
from silolib.params import params_for_level
from silolib.tables import RUN_COLUMNS, read_sweep_table, read_table, sweep_roles, table_row

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = os.path.join(REPO, "yade_scripts", "tables")
SWEEPS = sorted(glob.glob(os.path.join(TABLES, "*.sweep.table")))


# ---- pure functions ------------------------------------------------------------------------
def test_pareto_front_known_answer():
    # (cost, error): 0 (1, 0.5) front; 1 (2, 0.2) front; 2 (3, 0.3) dominated by 1;
    # 3 (4, 0.0) front; 4 (1, 0.6) dominated by 0; 5 missing error: on no front
    cost = [1, 2, 3, 4, 1, 0.5]
    err = [0.5, 0.2, 0.3, 0.0, 0.6, None]
    assert speed_error.pareto_front(cost, err) == [0, 1, 3]


def test_pareto_front_ties_and_edge_cases():
    assert speed_error.pareto_front([], []) == []
    assert speed_error.pareto_front([2, 2], [0.1, 0.1]) == [0, 1]          # equal points both kept
    assert speed_error.pareto_front([2, 2], [0.1, 0.2]) == [0]             # same cost, worse error
    assert speed_error.pareto_front([1, 2], [float("nan"), 0.1]) == [1]
    assert speed_error.pareto_front([5, 4, 3, 2, 1], [1, 2, 3, 4, 5]) == [4, 3, 2, 1, 0]  # all on it, by cost
    with pytest.raises(ValueError, match="costs"):
        speed_error.pareto_front([1, 2], [0.1])


def test_relative_errors():
    assert speed_error.relative_error(1.1, 1.0) == pytest.approx(0.1)
    assert speed_error.relative_error(-0.9, -1.0) == pytest.approx(0.1)   # relative to |ref|
    assert speed_error.relative_error(1.0, 0.0) is None
    assert speed_error.relative_error(None, 1.0) is None
    assert speed_error.relative_error(1.0, float("nan")) is None
    e = speed_error.relative_errors({"a": 2.0, "b": 0.5, "c": None}, {"a": 1.0, "b": 1.0, "c": 3.0}, "abc")
    assert e == {"a": pytest.approx(1.0), "b": pytest.approx(-0.5), "c": None}
    assert speed_error.max_abs_error(e) == pytest.approx(1.0)
    assert speed_error.max_abs_error({"a": None}) is None


def _rows(ref_run=True, scenario_of_runs="pea_silo"):
    def row(desc, roles, cpu, T, q, alpha):
        run = cpu is not None
        return dict(description=desc, roles=roles, level="quick", state_id=desc,
                    scenario=scenario_of_runs if run else None, cpu_time_s=cpu,
                    headlines=dict(emptying_time_s=T, flow_rate_kg_per_s=q, alpha=alpha) if run else None)
    return [row("ref", ("reference",), 50.0 if ref_run else None, 0.40, 1.0, 0.70),
            row("full", ("full",), 25.0, 0.42, 0.95, 0.70),      # max err 5 %
            row("quick", ("quick",), 8.0, 0.39, 1.02, 0.77),     # max err 10 % (alpha)
            row("bad", ("variant",), 30.0, 0.50, 1.0, 0.70),     # 25 %: dominated by full
            row("cheap", ("variant",), 4.0, 0.60, 1.0, None),    # 50 %
            row("never", ("variant",), None, None, None, None)]


def test_summarise_errors_front_and_roles():
    s = speed_error.summarise("pea_silo", _rows())
    by = {r["description"]: r for r in s["rows"]}
    assert by["full"]["errors"]["emptying_time_s"] == pytest.approx(0.05)
    assert by["full"]["errors"]["flow_rate_kg_per_s"] == pytest.approx(-0.05)
    assert by["quick"]["max_abs_error"] == pytest.approx(0.1)
    assert by["cheap"]["errors"]["alpha"] is None and by["cheap"]["max_abs_error"] == pytest.approx(0.5)
    assert by["ref"]["max_abs_error"] == 0.0 and by["ref"]["speedup_vs_reference"] == pytest.approx(1.0)
    assert by["quick"]["speedup_vs_reference"] == pytest.approx(50 / 8)
    assert not by["never"]["run"] and by["never"]["max_abs_error"] is None and not by["never"]["on_front"]
    assert s["front"] == ["cheap", "quick", "full", "ref"]
    assert not by["bad"]["on_front"]
    assert (s["reference"], s["quick"], s["full"], s["n_rows_run"]) == ("ref", "quick", "full", 5)


def test_summarise_refuses_missing_reference_and_mismatched_scenario():
    rows = [r for r in _rows() if "reference" not in r["roles"]]
    with pytest.raises(ValueError, match="exactly one reference row, found 0"):
        speed_error.summarise("pea_silo", rows)
    with pytest.raises(ValueError, match="exactly one reference row, found 2"):
        speed_error.summarise("pea_silo", _rows() + [dict(_rows()[0], description="ref2")])
    with pytest.raises(ValueError, match="no complete run stored"):
        speed_error.summarise("pea_silo", _rows(ref_run=False))
    with pytest.raises(ValueError, match="scenario 'vibrating_silo'"):
        speed_error.summarise("pea_silo", _rows(scenario_of_runs="vibrating_silo"))
    with pytest.raises(ValueError, match="has no analysis module"):
        speed_error.summarise("pea_sillo", _rows())


# ---- sweep tables ----------------------------------------------------------------------------
def test_every_scenario_has_a_sweep_table():
    from silolib.params import scenarios
    names = {os.path.basename(t).split(".")[0] for t in SWEEPS}
    assert names == set(scenarios())


@pytest.mark.parametrize("table", SWEEPS, ids=os.path.basename)
def test_sweep_tables_valid_and_quick_full_rows_are_the_levels(table):
    scenario = os.path.basename(table).split(".")[0]
    rows = read_sweep_table(table)
    ids = [params_for_level(scenario, r["level"], r["params"]).state_id for r in rows]
    assert len(set(ids)) == len(ids)                 # no two rows with the same physics
    for r, sid in zip(rows, ids):
        for level in ("quick", "full"):
            if level in r["roles"]:
                # the row marked as a level is a row of that level's table (same physics)
                assert r["level"] == level
                _, lrows, _ = read_table(os.path.join(TABLES, f"{scenario}.{level}.table"))
                level_ids = {params_for_level(scenario, level,
                                              {k: v for k, v in lr.items() if not k.startswith("!")
                                               and k not in RUN_COLUMNS}).state_id for lr in lrows}
                assert sid in level_ids, f"{r['description']} is not a row of {scenario}.{level}.table"


def _sweep(tmp_path, text):
    t = tmp_path / "x.sweep.table"
    t.write_text(text)
    return str(t)


def test_sweep_table_roles_checked(tmp_path):
    assert sweep_roles("full+reference") == ("full", "reference")
    with pytest.raises(ValueError, match="sweep_role"):
        sweep_roles("refrence")
    head = "seed sweep_role description level\n"
    with pytest.raises(ValueError, match="exactly one row with sweep_role 'reference'.*found 0"):
        read_sweep_table(_sweep(tmp_path, head + "1 quick a quick\n2 variant b quick\n"))
    with pytest.raises(ValueError, match="found 2"):
        read_sweep_table(_sweep(tmp_path, head + "1 reference a quick\n2 reference b quick\n"))
    with pytest.raises(ValueError, match="2 rows with sweep_role 'quick'"):
        read_sweep_table(_sweep(tmp_path, head + "1 reference a full\n2 quick b quick\n3 quick c quick\n"))
    with pytest.raises(ValueError, match=r"x.sweep.table:3: sweep_role"):
        read_sweep_table(_sweep(tmp_path, head + "1 reference a quick\n2 best b quick\n"))
    with pytest.raises(ValueError, match="missing column"):
        read_sweep_table(_sweep(tmp_path, "seed description level\n1 a quick\n"))
    rows = read_sweep_table(_sweep(tmp_path, head + "1 reference a quick\n2 variant b =\n"))
    assert rows[1]["params"] == {"seed": "2"} and rows[1]["roles"] == ("variant",) and rows[1]["level"] == "quick"


def test_sweep_role_is_a_run_column_and_misspelt_columns_still_refused(tmp_path):
    t = _sweep(tmp_path, "seed sweep_role description level\n1 reference a smoke\n")
    params, run = table_row(t, 2)
    assert params == {"seed": "1"} and run["sweep_role"] == "reference"
    t = _sweep(tmp_path, "seed sweep_rol description level\n1 reference a smoke\n")
    with pytest.raises(ValueError, match="missing column"):
        read_sweep_table(t)
    params, _ = table_row(t, 2)
    with pytest.raises(ValueError, match="sweep_rol"):
        params_for_level("pea_silo", "smoke", params)   # the runner and the driver refuse it
    import silolib.tables
    from yade_scripts import driver
    t = tmp_path / "pea_silo.sweep.table"
    t.write_text("seeed sweep_role description level\n1 reference a smoke\n")
    orig = silolib.tables.TABLES_DIR
    silolib.tables.TABLES_DIR = str(tmp_path)
    try:
        with pytest.raises(ValueError, match="seeed"):
            driver.plan_sweep_jobs(["pea_silo"], str(tmp_path / "out"), False)
    finally:
        silolib.tables.TABLES_DIR = orig


# ---- files: collect, refusals, json, figure, report --------------------------------------------
def _pea_record(params, level, scenario="pea_silo", completed=True, cpu=10.0):
    t = np.linspace(0, 1, 5)
    return io.RunRecord(scenario=scenario, state_id=params.state_id, params=params.as_dict(),
                        settings={"level": level}, time_series={"time": io.Series(t, "s", "time")},
                        fields={}, attrs={"cpu_time_s": cpu, "particle_steps_per_s": 1e6},
                        versions={}, completed=completed)


SWEEP_TEXT = ("timestep_fraction  seed  sweep_role  description  level\n"
              "0.1                1     reference   ref          smoke\n"
              "0.4                1     quick       fast         smoke\n"
              "0.3                1     variant     mid          smoke\n")


def _write_sweep_runs(tmp_path, fake_headlines, monkeypatch, cpus=(40.0, 5.0)):
    table = _sweep(tmp_path, SWEEP_TEXT)
    sweep_root = tmp_path / "out" / "sweep"
    for tf, cpu in zip((0.1, 0.4), cpus):
        p = params_for_level("pea_silo", "smoke", {"timestep_fraction": tf, "seed": 1})
        io.write_run(io.run_path(str(sweep_root), "pea_silo", p.state_id),
                     _pea_record(p, "smoke", cpu=cpu))
    monkeypatch.setattr(speed_error, "headlines",
                        lambda scenario, rec: fake_headlines[rec.params["timestep_fraction"]])
    return table, str(tmp_path / "out"), str(sweep_root)


def test_analyze_writes_json_figure_and_report_shows_the_front(tmp_path, monkeypatch):
    fake = {0.1: dict(emptying_time_s=0.40, flow_rate_kg_per_s=1.0, alpha=0.7),
            0.4: dict(emptying_time_s=0.41, flow_rate_kg_per_s=0.9, alpha=0.7)}
    table, out, sweep_root = _write_sweep_runs(tmp_path, fake, monkeypatch)
    res, origin = pipeline.speed_against_error(out, "pea_silo", table, sweep_root)
    assert origin == "runs"
    by = {r["description"]: r for r in res["rows"]}
    assert by["fast"]["max_abs_error"] == pytest.approx(0.1) and by["fast"]["cpu_time_s"] == 5.0
    assert not by["mid"]["run"] and res["front"] == ["fast", "ref"]
    js = json.load(open(os.path.join(out, "pea_silo", "speed_error.json")))
    assert js["front"] == ["fast", "ref"] and js["quick"] == "fast"
    csv = open(os.path.join(out, "pea_silo", "figures", "speed_error.csv")).read().splitlines()
    assert csv[0].startswith("description,roles,cpu_time_s,max_abs_error,on_front") and len(csv) == 3
    assert os.path.getsize(os.path.join(out, "pea_silo", "figures", "speed_error.png")) > 1000
    md, html = report.build_report(out, ["pea_silo"])
    text = open(md).read()
    assert "![speed_error.png](pea_silo/figures/speed_error.png)" in text
    assert "Pareto front (by cost): fast, ref." in text and "| mid | variant | smoke | not run |" in text
    fast_line = [ln for ln in text.splitlines() if ln.startswith("| fast |")][0]
    assert "0.41 (+2.5 %)" in fast_line and "0.9 (-10.0 %)" in fast_line and fast_line.endswith("| 10.0 % | yes |")
    assert "Speed-against-error fronts: 1 of 1" in text
    assert "data:image/png;base64" in open(html).read()


def test_report_says_when_there_is_no_sweep_data(tmp_path):
    (tmp_path / "vibrating_silo").mkdir()
    md, _ = report.build_report(str(tmp_path), ["vibrating_silo"])
    text = open(md).read()
    assert "No sweep data stored" in text and "vibrating_silo.sweep.table" in text
    assert "Speed-against-error fronts: 0 of 1" in text


def test_collect_refuses_mismatched_runs_and_skips_incomplete(tmp_path, monkeypatch):
    fake = {0.1: dict(emptying_time_s=0.4), 0.4: dict(emptying_time_s=0.4)}
    table, out, sweep_root = _write_sweep_runs(tmp_path, fake, monkeypatch)
    p = params_for_level("pea_silo", "smoke", {"timestep_fraction": 0.3, "seed": 1})
    path = io.run_path(sweep_root, "pea_silo", p.state_id)
    io.write_run(path, _pea_record(p, "smoke", completed=False))
    rows = speed_error.collect("pea_silo", table, sweep_root)
    assert [r["headlines"] is not None for r in rows] == [True, True, False]   # incomplete = not run
    io.write_run(path, _pea_record(p, "smoke", scenario="vibrating_silo"))
    with pytest.raises(ValueError, match="scenario 'vibrating_silo', expected 'pea_silo'"):
        speed_error.collect("pea_silo", table, sweep_root)
    io.write_run(path, _pea_record(p, "quick"))
    with pytest.raises(ValueError, match="level 'quick'"):
        speed_error.collect("pea_silo", table, sweep_root)
    # a sweep table read for the wrong scenario: its columns are not that scenario's
    with pytest.raises(ValueError, match=r"\(soybean_silo\).*cohesion_over_cmax"):
        speed_error.collect("soybean_silo", _sweep(tmp_path, SWEEP_TEXT.replace("seed ", "cohesion_over_cmax ")),
                            sweep_root)


def test_analyze_refuses_sweep_without_reference_run_and_removes_stale_json(tmp_path, monkeypatch):
    fake = {0.1: dict(emptying_time_s=0.4), 0.4: dict(emptying_time_s=0.41)}
    table, out, sweep_root = _write_sweep_runs(tmp_path, fake, monkeypatch)
    assert speed_error.analyze(out, "pea_silo", table, sweep_root) is not None
    ref = params_for_level("pea_silo", "smoke", {"timestep_fraction": 0.1, "seed": 1})
    os.unlink(io.run_path(sweep_root, "pea_silo", ref.state_id))
    with pytest.raises(ValueError, match="reference row 'ref' has no complete run"):
        speed_error.analyze(out, "pea_silo", table, sweep_root)
    assert not os.path.exists(io.speed_error_path(out, "pea_silo"))
    md, _ = report.build_report(out, ["pea_silo"])
    assert "1 sweep run file(s) are stored" in open(md).read()      # not "no sweep data"
    for f in glob.glob(os.path.join(sweep_root, "pea_silo", "runs", "*.h5")):
        os.unlink(f)
    assert speed_error.analyze(out, "pea_silo", table, sweep_root) is None


def test_report_refuses_mismatched_speed_error_json(tmp_path):
    d = tmp_path / "pea_silo"
    d.mkdir()
    (d / "speed_error.json").write_text(json.dumps(dict(scenario="vibrating_silo", rows=[], front=[],
                                                        reference="r", headlines=[])))
    with pytest.raises(ValueError, match="expected 'pea_silo'"):
        report.build_report(str(tmp_path), ["pea_silo"])
    (d / "speed_error.json").write_text('{"scenario": "pea_silo", "rows": [')
    with pytest.raises(ValueError, match="truncated"):
        report.build_report(str(tmp_path), ["pea_silo"])
    (d / "speed_error.json").write_text(json.dumps(dict(scenario="pea_silo", rows=[])))
    with pytest.raises(ValueError, match="missing key 'front'"):
        report.build_report(str(tmp_path), ["pea_silo"])


def test_driver_sweep_option_parsing(tmp_path, capsys):
    from yade_scripts import driver
    with pytest.raises(SystemExit) as e:
        driver.main(["--sweep", "--level", "quick", "--out", str(tmp_path)])
    assert e.value.code == 2 and "--level: not allowed with argument --sweep" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        driver.main(["--sweep", "--redraw", "--out", str(tmp_path)])
    assert e.value.code == 2 and "--sweep: not with --redraw" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())            # nothing written


def test_driver_sweep_jobs_apart_from_level_runs_and_reuse_a_level_run(tmp_path, monkeypatch):
    from yade_scripts import driver
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "pea_silo.sweep.table").write_text(SWEEP_TEXT)
    import silolib.tables
    monkeypatch.setattr(silolib.tables, "TABLES_DIR", str(tmp_path / "tables"))
    out = tmp_path / "out"
    fast = params_for_level("pea_silo", "smoke", {"timestep_fraction": 0.4, "seed": 1})
    mid = params_for_level("pea_silo", "smoke", {"timestep_fraction": 0.3, "seed": 1})
    io.write_run(str(out / "pea_silo" / "runs" / f"{fast.state_id}.h5"), _pea_record(fast, "smoke"))
    io.write_run(str(out / "pea_silo" / "runs" / f"{mid.state_id}.h5"), _pea_record(mid, "quick"))  # other level
    jobs = driver.plan_sweep_jobs(["pea_silo", "vibrating_silo"], str(out), False)
    assert [j.description for j in jobs] == ["ref", "fast", "mid"]          # no vibrating table here
    assert all(j.path.startswith(str(out / "sweep" / "pea_silo" / "runs")) for j in jobs)
    assert all(j.log.startswith(str(out / "sweep" / "pea_silo" / "logs")) for j in jobs)
    assert [j.status for j in jobs] == ["waiting", "done (copied level run)", "waiting"]
    assert io.is_complete(jobs[1].path, "pea_silo")
    assert [j.status for j in driver.plan_sweep_jobs(["pea_silo"], str(out), False)][1] == "done (stored)"
    assert all(j.status == "waiting" for j in driver.plan_sweep_jobs(["pea_silo"], str(out), True))  # --force


def test_headlines_left_out_of_the_max(monkeypatch):
    monkeypatch.setattr(speed_error, "not_in_max", lambda scenario: {"alpha": "test"})
    s = speed_error.summarise("pea_silo", _rows())
    by = {r["description"]: r for r in s["rows"]}
    assert by["quick"]["errors"]["alpha"] == pytest.approx(0.1)           # still computed and shown
    assert by["quick"]["max_abs_error"] == pytest.approx(0.025)           # but not counted
    assert s["not_in_max"] == {"alpha": "test"}
    assert speed_error.max_abs_error({"a": 0.5, "b": -0.1}, exclude=("a",)) == pytest.approx(0.1)


@pytest.mark.parametrize("scenario", ["pea_silo", "silo_bottoms_2d", "vibrating_silo", "soybean_silo"])
def test_stored_measured_sweep_summaries_load_and_redraw(tmp_path, scenario):
    """The measured sweep summaries kept in docs/speed_error/ are what a fresh clone's
    report shows: they must load, be marked with their origin, redraw their figure, and be
    consistent (reference row error 0, front rows among the run rows, quick row present)."""
    from analysis import speed_error
    res, origin = pipeline.speed_against_error(str(tmp_path), scenario)
    assert origin == "stored" and res is not None and "docs/speed_error" in res["source"]
    assert all(os.path.exists(os.path.join(tmp_path, f)) for f in res["figures"])
    names = {r["description"] for r in res["rows"] if r["run"]}
    assert set(res["front"]) <= names and res["reference"] in res["front"]
    ref = [r for r in res["rows"] if r["description"] == res["reference"]][0]
    assert all(abs(e) < 1e-12 for e in ref["errors"].values() if e is not None)
    assert any("quick" in r["roles"] for r in res["rows"] if r["run"])
    again = speed_error.load(str(tmp_path), scenario)
    assert again["source"] == res["source"]
