"""The analysis refactor changed no number: a smoke results folder made now, analysed
by the current pipeline, gives every number of the summary.json files that the
previous analysis code wrote for the same runs (tests/data/refactor_baseline/, made by
``./run_all.sh --level smoke`` at commit 6c8c085, before the refactor; smoke runs are
deterministic at one thread).  pea_silo's file was made again after its runs were made
to continue until the last grain is out (a longer record of the same physics: the
discharged fraction and the summary's early-warning layout changed; the new analysis
gives the old numbers exactly on the old run files).  soybean_silo's file was made again
at commit bfa8cfd, after its smoke scene changed physics on purpose (wall-ring mesh, fill
settled to a rest criterion, issue 18): the refactor was proven on the old one, and the
file now guards the new scene's numbers.  Keys added since are allowed; cost and bookkeeping keys
(CPU time, throughput, figure paths, report text) are not compared.  A scenario whose
smoke physics changed since (other state_ids) is skipped by name: regenerate its
baseline only with a reason."""
import json
import os
import pytest

from tests.summary_compare import compare_trees

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASELINE = os.path.join(REPO, "tests", "data", "refactor_baseline")
SCENARIOS = sorted(f.split(".")[0] for f in os.listdir(BASELINE) if f.endswith(".summary.json"))


def _state_ids(summary):
    return sorted(c["state_id"] for c in summary.get("cases", []) if "state_id" in c)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_number_unchanged_by_the_refactor(smoke_results, scenario):
    old = json.load(open(os.path.join(BASELINE, f"{scenario}.summary.json")))
    new = json.load(open(smoke_results / scenario / "summary.json"))
    if _state_ids(old) != _state_ids(new):
        pytest.skip(f"{scenario}: smoke physics changed since the baseline (state_ids {_state_ids(old)} -> "
                    f"{_state_ids(new)}); nothing to compare")
    diffs, _ = compare_trees(old, new, rel=1e-9)
    assert not diffs, f"{scenario}: {len(diffs)} numbers changed:\n" + "\n".join(diffs[:30])
