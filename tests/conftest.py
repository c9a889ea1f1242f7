import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


@pytest.fixture(scope="session")
def smoke_results(tmp_path_factory):
    """One smoke-level ``./run_all.sh`` of every scenario (runs, analyses, report), made
    once per test session and shared by the tests that read a whole results folder."""
    out = tmp_path_factory.mktemp("smoke_results")
    res = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--out", str(out),
                          "-j", "2"], cwd=REPO, capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return out
