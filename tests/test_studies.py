"""Study summaries (analysis.pipeline.load_study / store_study): this results folder's
file first, else the stored measured copy in docs/studies; bad files refused."""
import json

import pytest

from analysis import pipeline
from analysis.scenario import Study
from analysis.vibrating_silo import STUDIES

ARCH = Study(title="silo_bottoms_2d arching study", required_keys=("runs", "by_outlet_width"))
BOX = STUDIES["box_size"]


def test_load_prefers_this_results_folder(tmp_path):
    d = tmp_path / "silo_bottoms_2d"
    d.mkdir()
    (d / "arches_study.json").write_text(json.dumps(dict(scenario="silo_bottoms_2d", runs=[], by_outlet_width=[])))
    s = pipeline.load_study(str(tmp_path), "silo_bottoms_2d", "arches", ARCH)
    assert s["source"] == "this results folder" and s["runs"] == []


def test_load_falls_back_to_the_stored_copy(tmp_path):
    s = pipeline.load_study(str(tmp_path), "silo_bottoms_2d", "arches", ARCH)
    assert s is not None and s["source"].startswith("docs/studies/silo_bottoms_2d_arches.json (measured ")
    assert len(s["runs"]) == 9
    assert pipeline.load_study(str(tmp_path), "silo_bottoms_2d", "no_such_study", ARCH) is None


def test_stored_box_size_study_loads_with_its_content(tmp_path):
    s = pipeline.load_study(str(tmp_path), "vibrating_silo", "box_size", BOX)
    assert s["source"].startswith("docs/studies/vibrating_silo_box_size.json (measured 2026-12-13, commit f9a68d9")
    assert len(s["runs"]) == 4
    # the measured ratios the docs quote (docs/vibrating_silo.md, box-size study)
    assert s["comparison"]["large_over_small_flow_rate"] == pytest.approx(0.888, abs=5e-4)
    assert s["comparison"]["scaled_rate_ratio_estimated_shear"] == pytest.approx(1.045, abs=5e-4)
    verdicts = [r["verdict"] for r in BOX.report_rows(s)]
    assert verdicts == ["reproduced", "reproduced"]


def test_incomplete_or_foreign_study_is_refused(tmp_path):
    d = tmp_path / "vibrating_silo"
    d.mkdir()
    (d / "box_size_study.json").write_text(json.dumps(dict(scenario="vibrating_silo", runs=[])))
    with pytest.raises(ValueError, match="missing key 'comparison'"):
        pipeline.load_study(str(tmp_path), "vibrating_silo", "box_size", BOX)
    (d / "box_size_study.json").write_text(json.dumps(dict(scenario="pea_silo", runs=[], comparison=None)))
    with pytest.raises(ValueError, match="summary of scenario 'pea_silo'"):
        pipeline.load_study(str(tmp_path), "vibrating_silo", "box_size", BOX)
    (d / "box_size_study.json").write_text("{truncated")
    with pytest.raises(ValueError, match="unreadable or truncated"):
        pipeline.load_study(str(tmp_path), "vibrating_silo", "box_size", BOX)
    with pytest.raises(ValueError, match="no box_size study"):
        pipeline.store_study(str(tmp_path / "empty"), "vibrating_silo", "box_size", "today", "abc")
    with pytest.raises(ValueError, match="has no study 'no_such_study'"):
        pipeline.store_study(str(tmp_path), "vibrating_silo", "no_such_study", "today", "abc")


def test_stored_box_size_study_predates_the_quick_time_step_change():
    """The stored study's runs are the table's rows at the quick level's former time-step
    fraction 0.25 (the level now uses 0.4, docs/vibrating_silo.md): rebuilding the study
    from the table as it stands runs other state_ids.  This pins that fact, so the day the
    study is rerun (or the table pins 0.25) this test must be updated with it."""
    from silolib.params import params_for_level
    from silolib.tables import RUN_COLUMNS, read_table, study_table
    ids = pipeline.study_state_ids("vibrating_silo", "box_size")
    assert len(ids) == 4 and len(set(ids)) == 4
    _, rows, _ = read_table(study_table("vibrating_silo", "box_size"))
    at_025 = [params_for_level("vibrating_silo", "quick",
                               dict({k: v for k, v in r.items() if not k.startswith("!") and k not in RUN_COLUMNS},
                                    timestep_fraction="0.25")).state_id for r in rows]
    stored = pipeline.load_study("/nonexistent", "vibrating_silo", "box_size", BOX)
    assert {r["state_id"] for r in stored["runs"]} == set(at_025)
    assert not set(at_025) & set(ids)


def test_box_size_table_rows_are_the_stored_studys_runs():
    """The study's table reproduces the stored study: the same state_ids (time step 0.25)."""
    s = pipeline.load_study("/nonexistent", "vibrating_silo", "box_size", BOX)
    assert sorted(pipeline.study_state_ids("vibrating_silo", "box_size")) == sorted(r["state_id"] for r in s["runs"])
