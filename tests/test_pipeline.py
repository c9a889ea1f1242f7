"""The generic floor: paper values and the tolerance policy, report rows, measured
costs and the driver's start order, dry run and ETA (known answers, no YADE)."""
import os
import subprocess
import sys
from types import SimpleNamespace as NS

import pytest

from analysis import costs, paper

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ---- paper values and the tolerance policy ------------------------------------------------
def test_paper_value_uses_the_papers_uncertainty():
    v = paper.PaperValue(0.88, "s", "seed 000, Sec. 3", uncertainty=0.04)
    assert v.band == pytest.approx(0.04)
    assert v.verdict(0.92) == paper.REPRODUCED and v.verdict(0.9201) == paper.NOT_REPRODUCED
    assert v.verdict(None) == paper.NOT_REPRODUCED and v.verdict(float("nan")) == paper.NOT_REPRODUCED
    assert "paper's uncertainty" in v.tolerance_text()


def test_tolerance_needs_a_reason_and_a_wide_reason_above_25_percent():
    with pytest.raises(ValueError, match="written reason"):
        paper.PaperValue(1.0, "1", "seed", tolerance_rel=0.1)
    with pytest.raises(ValueError, match="wider than"):
        paper.PaperValue(38.0, "1/s", "seed 003, Sec. IV", tolerance_rel=0.5, reason="estimate")
    v = paper.PaperValue(38.0, "1/s", "seed 003, Sec. IV", tolerance_rel=0.5, reason="estimate",
                         wide_reason="the paper's number is an order-of-magnitude estimate")
    assert v.verdict(20.0) == paper.REPRODUCED and v.verdict(18.0) == paper.NOT_REPRODUCED
    assert "wider than ±25 %" in v.tolerance_text()
    with pytest.raises(ValueError, match="exactly one"):
        paper.PaperValue(1.0, "1", "seed", uncertainty=0.1, tolerance=0.1)
    with pytest.raises(ValueError, match="source"):
        paper.PaperValue(1.0, "1", "", uncertainty=0.1)


def test_range_claim_and_rows():
    r = paper.PaperRange(0.25, 1.0, "1", "seed 000, Fig. 5")
    assert r.verdict(0.25) == paper.REPRODUCED and r.verdict(0.1) == paper.NOT_REPRODUCED
    row = paper.row("threshold", r, 0.1, headline="threshold")
    assert row["verdict"] == paper.NOT_REPRODUCED and row["difference"] == pytest.approx(-0.15)
    c = paper.PaperClaim("flat bottom fastest", "seed 002, Fig. 3", "flat rate > others by more than the spread")
    assert paper.row("order", c, "flat > hopper", holds=True)["verdict"] == paper.REPRODUCED
    assert paper.row("order", c, "n/a", holds=None)["verdict"] == paper.NOT_REPRODUCED
    unres = paper.row("tube ratio", paper.PaperValue(1.38, "1", "seed 001", uncertainty=0.1), 0.89,
                      resolved=False, not_resolved_why="tube bore 3.1 grains at x2.5")
    assert unres["verdict"] == paper.NOT_RESOLVED and unres["verdict_if_resolved"] == paper.NOT_REPRODUCED
    with pytest.raises(ValueError, match="not_resolved_why"):
        paper.row("x", None, 1.0, resolved=False)
    assert paper.row("x", None, 1.0)["verdict"] == paper.NO_PAPER_VALUE
    with pytest.raises(ValueError, match="verdict"):
        paper.check_rows([dict(row, verdict="fine")], "here")
    with pytest.raises(ValueError, match="lacks"):
        paper.check_rows([{"quantity": "x"}], "here")


# ---- costs, start order, dry run, ETA ----------------------------------------------------------
def test_wall_time_longest_first_known_answer():
    assert costs.wall_time([], 2) == 0.0
    assert costs.wall_time([10, 10, 10], 2) == 20.0
    assert costs.wall_time([7, 5, 4, 3, 1], 2) == 10.0     # 7+3 / 5+4+1
    with pytest.raises(ValueError, match="n_parallel"):
        costs.wall_time([1], 0)


def test_estimate_falls_back_to_the_scenario_mean_then_unknown():
    stored = {"a": {"id1": dict(level="quick", cpu_time_s=100.0), "id2": dict(level="quick", cpu_time_s=300.0),
                    "id3": dict(level="smoke", cpu_time_s=1.0)}}
    assert costs.estimate(stored, "a", "quick", "id1")[0] == 100.0
    est, why = costs.estimate(stored, "a", "quick", "other")
    assert est == 200.0 and "mean of 2" in why
    assert costs.estimate(stored, "a", "full", "id1") == (None, "not measured")
    assert costs.estimate(stored, "b", "quick", "x") == (None, "not measured")


def test_stored_costs_load_and_cover_every_smoke_row():
    from silolib.params import scenarios
    from yade_scripts import driver
    stored = costs.load_stored()
    jobs = driver.attach_estimates(driver.plan_jobs(scenarios(), "smoke", "/nonexistent", False), stored)
    assert jobs and all(j.estimate_s is not None for j in jobs)


def _job(s, est):
    return NS(scenario=s, estimate_s=est, t_start=0.0)


def test_start_order_longest_estimate_first_unknown_first():
    from yade_scripts import driver
    jobs = [_job("p", 10.0), _job("s", 2000.0), _job("x", None), _job("v", 135.0), _job("p", 80.0)]
    order = driver.start_order(jobs)
    assert [j.estimate_s for j in order] == [None, 2000.0, 135.0, 80.0, 10.0]


def test_eta_from_estimates_then_scaled_by_measured_runs():
    from yade_scripts import driver
    todo = [_job("p", 10.0), _job("p", 30.0), _job("u", None)]
    running = [NS(scenario="s", estimate_s=500.0, t_start=100.0)]
    # before any run finished: (10 + 30 + (500 - 200 elapsed)) / 2 = 170 s; u is named
    text = driver.eta_text(todo, running, {}, 2, now=300.0)
    assert text.startswith("ETA ~170 s + 1 u run(s) not yet timed")
    # p's finished runs took twice their estimate: p counts 2 x (10 + 30) = 80 -> (80 + 300) / 2 = 190
    text = driver.eta_text(todo, running, {"p": [(40.0, 20.0)]}, 2, now=300.0)
    assert text.startswith("ETA ~190 s")
    assert driver.eta_text([_job("u", None)], [], {}, 2, 0.0).startswith("ETA: no measured cost for 1 u")


def test_dry_run_lists_runs_and_refuses_contradictions(tmp_path):
    res = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--dry-run", "--level", "smoke",
                          "--out", str(tmp_path / "never")], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "run(s) to start" in res.stdout and "wall at -j 2" in res.stdout
    assert not (tmp_path / "never").exists()          # a dry run writes nothing
    bad = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--dry-run", "--redraw"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--dry-run" in bad.stderr


def test_reference_summary_round_trip_says_when_it_is_partial(tmp_path, monkeypatch):
    """store_reference keeps a reference folder's summary with the table's row count;
    load_reference from another folder shows it and names a run that stopped early."""
    import json
    from analysis import io, pipeline
    from silolib.tables import level_table, read_table
    monkeypatch.setattr(io, "stored_dir", lambda kind: str(tmp_path / "docs" / kind))
    scen = "vibrating_silo"
    n_table = len(read_table(level_table(scen, "reference"))[1])
    row = paper.row("M_s [kg]", None, 0.0226, headline="janssen_static")
    ref_out = tmp_path / "ref"
    os.makedirs(ref_out / scen)
    (ref_out / scen / "summary.json").write_text(json.dumps(
        dict(scenario=scen, level="reference", n_runs=2, report=[row])))
    path = pipeline.store_reference(str(ref_out), scen, "2026-12-17", "abc1234")
    stored = json.load(open(path))
    assert stored["table_rows"] == n_table and stored["stored_commit"] == "abc1234" and "figures" not in stored
    got = pipeline.load_reference(str(tmp_path / "quick"), scen)
    assert f"partial: 2 of the table's {n_table} rows run" in got["source"]
    assert got["report"][0]["headline"] == "janssen_static"
    # a complete reference says nothing of the kind
    (ref_out / scen / "summary.json").write_text(json.dumps(
        dict(scenario=scen, level="reference", n_runs=n_table, report=[row])))
    pipeline.store_reference(str(ref_out), scen, "2026-12-17", "abc1234")
    assert "partial" not in pipeline.load_reference(str(tmp_path / "quick"), scen)["source"]
    # a quick folder is not a reference to store
    (ref_out / scen / "summary.json").write_text(json.dumps(dict(scenario=scen, level="quick", n_runs=1, report=[row])))
    with pytest.raises(ValueError, match="no reference-level summary"):
        pipeline.store_reference(str(ref_out), scen, "2026-12-17", "abc1234")


def test_report_says_which_levels_a_scenario_without_runs_has():
    from analysis import report
    text = report.no_summary_text("pea_cohesion_test")
    assert "smoke" in text and "reference" in text and "quick" not in text


def test_readme_shows_a_stored_reference_of_a_scenario_without_runs(tmp_path, monkeypatch):
    """A scenario measured only at the reference level (a calibration) shows its stored
    rows in the README tables; without a stored copy it says only that nothing ran."""
    import json
    from analysis import io, report
    monkeypatch.setattr(io, "stored_dir", lambda kind: str(tmp_path / "docs" / kind))
    scen = "pea_cohesion_test"
    empty = tmp_path / "quick"
    os.makedirs(empty)
    assert "Stored reference level" not in report.readme_tables(str(empty), [scen])
    row = paper.row("bulk cohesion c [Pa]", None, 157.0, ours_text="157 ± 41 Pa", headline="bulk_cohesion_g1.59")
    os.makedirs(tmp_path / "docs" / "studies")
    (tmp_path / "docs" / "studies" / f"{scen}_reference.json").write_text(json.dumps(
        dict(scenario=scen, level="reference", n_runs=26, table_rows=42, stored_on="2026-12-17",
             stored_commit="abc1234", report=[row])))
    text = report.readme_tables(str(empty), [scen])
    assert "Stored reference level" in text and "partial: 26 of the table's 42 rows run" in text
    assert "| bulk cohesion c [Pa] | 157 ± 41 Pa | no paper value |" in text


def test_a_job_reads_its_row_from_the_table_as_planned(tmp_path):
    # a table edited (rows reordered, one removed) while the driver runs must not change
    # which row a job started later runs: the job reads a copy of the planned text
    from silolib.tables import batch_row_from_env, table_row
    from yade_scripts import driver
    table = tmp_path / "pea_silo.mine.table"
    table.write_text("cohesion_over_cmax seed level\n0.0 1 smoke\n0.1 2 smoke\n")
    jobs = driver._jobs_of_table("pea_silo", str(table), str(tmp_path / "out"))
    table.write_text("cohesion_over_cmax seed level\n0.25 3 smoke\n")
    rows = [table_row(*batch_row_from_env(f"{driver.table_snapshot(j)}:{j.line}"))[0] for j in jobs]
    assert [(r["cohesion_over_cmax"], r["seed"]) for r in rows] == [("0.0", "1"), ("0.1", "2")]
    snaps = {driver.table_snapshot(j) for j in jobs}
    assert len(snaps) == 1 and os.path.dirname(snaps.pop()) == str(tmp_path / "out" / "pea_silo" / "tables")
    assert not any(p.name.startswith(".") for p in (tmp_path / "out" / "pea_silo" / "tables").iterdir())
