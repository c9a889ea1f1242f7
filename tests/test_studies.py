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


def test_box_size_table_rows_are_the_stored_studys_runs():
    """The study's table reproduces the stored study: the same state_ids (time step 0.25)."""
    s = pipeline.load_study("/nonexistent", "vibrating_silo", "box_size", BOX)
    assert sorted(pipeline.study_state_ids("vibrating_silo", "box_size")) == sorted(r["state_id"] for r in s["runs"])
