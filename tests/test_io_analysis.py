"""HDF5 schema round trip, refusal of bad files, discharge analysis, report builder."""
import json
import os

import h5py
import numpy as np
import pytest

from analysis import discharge, io, report
from silolib.params.pea_silo import PeaSiloParams


def _record(completed=True, scenario="pea_silo"):
    t = np.linspace(0, 1, 11)
    p = PeaSiloParams()
    return io.RunRecord(scenario=scenario, state_id=p.state_id, params=p.as_dict(),
                        settings={"level": "smoke"},
                        time_series={"time": io.Series(t, "s", "simulated time"),
                                     "discharged_mass": io.Series(t ** 2, "kg", "mass out"),
                                     "force_bottom": io.Series(np.c_[t, t, -t], "N", "force")},
                        fields={"final_ids": io.Series(np.arange(4), "1", "ids")},
                        attrs={"cpu_time_s": 1.5, "phases": [{"name": "settle"}]},
                        versions={"yade": "2023.02a"}, completed=completed)


def test_round_trip(tmp_path):
    path = str(tmp_path / "r.h5")
    io.write_run(path, _record())
    r = io.read_run(path, scenario="pea_silo")
    assert r.completed and r.params == PeaSiloParams().as_dict()
    assert np.array_equal(r.series("discharged_mass"), np.linspace(0, 1, 11) ** 2)
    assert r.time_series["force_bottom"].units == "N" and r.time_series["force_bottom"].data.shape == (11, 3)
    assert r.attrs["cpu_time_s"] == 1.5 and r.attrs["phases"][0]["name"] == "settle"
    assert PeaSiloParams(**r.params).state_id == r.state_id
    assert [f for f in os.listdir(tmp_path)] == ["r.h5"]  # no temporary left


def test_incomplete_refused_unless_allowed(tmp_path):
    path = str(tmp_path / "r.h5")
    io.write_run(path, _record(completed=False))
    with pytest.raises(io.RunFileError, match="not marked completed"):
        io.read_run(path)
    assert not io.read_run(path, allow_incomplete=True).completed
    assert not io.is_complete(path)


def test_other_scenario_schema_truncated_missing(tmp_path):
    path = str(tmp_path / "r.h5")
    io.write_run(path, _record())
    with pytest.raises(io.RunFileError, match="scenario 'pea_silo', expected 'vibrating_silo'"):
        io.read_run(path, scenario="vibrating_silo")
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 0
    with pytest.raises(io.RunFileError, match="schema version 0"):
        io.read_run(path)
    io.write_run(path, _record())
    data = open(path, "rb").read()
    open(path, "wb").write(data[: len(data) // 2])
    with pytest.raises(io.RunFileError, match="truncated or corrupt"):
        io.read_run(path)
    with pytest.raises(io.RunFileError, match="no such run file"):
        io.read_run(str(tmp_path / "nope.h5"))


def test_write_refuses_series_without_units_or_wrong_length(tmp_path):
    r = _record()
    r.time_series["bad"] = io.Series(np.zeros(11), "", "no units")
    with pytest.raises(ValueError, match="units"):
        io.write_run(str(tmp_path / "x.h5"), r)
    r = _record()
    r.time_series["short"] = io.Series(np.zeros(3), "m", "short")
    with pytest.raises(ValueError, match="length"):
        io.write_run(str(tmp_path / "x.h5"), r)
    assert os.listdir(tmp_path) == []


def test_json_refuses_nan_and_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        io.write_json(str(tmp_path / "s.json"), {"x": float("nan")})
    assert os.listdir(tmp_path) == []


# ---- discharge ----------------------------------------------------------------------------
def test_flow_rate_and_emptying_time_known_answer():
    rate, M = 0.25, 1.0                                  # kg/s, kg
    exits = np.linspace(0.0, 4.0, 401)[1:]               # one "grain" every 0.01 s
    t, m = discharge.cumulative_discharge(exits + 2.0, np.full(400, M / 400), t_open=2.0)
    fr = discharge.mass_flow_rate(t, m, M)
    assert fr.rate_kg_per_s == pytest.approx(rate, rel=1e-6) and fr.linearity_r2 > 0.9999
    assert discharge.emptying_time(t, m, M, 0.99) == pytest.approx(3.96, abs=1e-9)
    assert np.isnan(discharge.emptying_time(t[:100], m[:100], M))
    with pytest.raises(ValueError, match="exit_time"):
        discharge.cumulative_discharge([np.nan], [1.0], 0.0)


def test_bed_height_from_mass_hopper_geometry():
    p = PeaSiloParams()
    hs = np.array([0.21, 0.15, 0.1, 0.05, 0.0])
    mass = np.array([p.bed_cross_section_m2(h) for h in hs]) / p.bed_cross_section_m2()  # rho*depth = 1
    h = discharge.bed_height_from_mass(mass, 1.0, 0.21, p.bed_cross_section_m2, n_table=20001)
    assert h == pytest.approx(hs, abs=2e-5)


def test_flow_stopped():
    assert discharge.flow_stopped([0.1, 0.2], t_end=3.0, window_s=2.0)
    assert not discharge.flow_stopped([0.1, 2.5], t_end=3.0, window_s=2.0)


# ---- report ----------------------------------------------------------------------------------
def _summary(tmp_path, folder="pea_silo", with_run=True, **over):
    d = tmp_path / folder
    d.mkdir(exist_ok=True)
    if with_run:   # a summary stands for the stored runs: one smoke run of the scenario
        io.write_run(str(d / "runs" / "a.h5"), _record())
    s = dict(scenario=folder, level="smoke", figures=[],
             report=[dict(quantity="T_d [s]", paper="0.88 ± 0.04", ours=0.9, difference="+2 %",
                          tolerance="10 %", verdict="reproduced")])
    s.update(over)
    (d / "summary.json").write_text(json.dumps(s))


def test_report_builds_and_counts(tmp_path):
    _summary(tmp_path)
    md, html = report.build_report(str(tmp_path), ["pea_silo"])
    text = open(md).read()
    assert "**1 of 1**" in text and "0.88 ± 0.04" in text
    page = open(html).read()
    assert "<table>" in page and "<b>1 of 1</b>" in page and "**" not in page
    assert "Verdicts at a glance" in text


def test_report_refuses_a_summary_without_runs(tmp_path):
    _summary(tmp_path, with_run=False)
    with pytest.raises(ValueError, match="without any completed run file"):
        report.build_report(str(tmp_path), ["pea_silo"])


@pytest.mark.parametrize("over, msg", [
    (dict(scenario="vibrating_silo"), "expected 'pea_silo'"),
    (dict(report=[dict(quantity="x")]), "lacks"),
    (dict(figures=["pea_silo/figures/missing.png"]), "missing"),
])
def test_report_refuses_mismatched_inputs(tmp_path, over, msg):
    _summary(tmp_path, **over)
    with pytest.raises(ValueError, match=msg):
        report.build_report(str(tmp_path), ["pea_silo"])
    assert not (tmp_path / "REPORT.md").exists()


def test_report_refuses_incomplete_summary(tmp_path):
    d = tmp_path / "pea_silo"
    d.mkdir()
    (d / "summary.json").write_text('{"level": "smoke", "rep')
    with pytest.raises(ValueError, match="truncated"):
        report.build_report(str(tmp_path), ["pea_silo"])
    (d / "summary.json").write_text('{"level": "smoke"}')
    with pytest.raises(ValueError, match="missing key 'report'"):
        report.build_report(str(tmp_path), ["pea_silo"])


def test_report_refuses_stale_level(tmp_path):
    _summary(tmp_path, level="quick")
    with pytest.raises(ValueError, match="stale summary"):
        report.build_report(str(tmp_path), ["pea_silo"])


def test_atomic_writes_get_the_mode_of_a_plain_open(tmp_path):
    """Stored summaries are read by others: not the private 0600 of a temporary file."""
    path = io.write_json(str(tmp_path / "s.json"), {"a": 1})
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~umask
