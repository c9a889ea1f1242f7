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


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (``./run_tests.sh`` uses ``-n 2 --dist loadgroup`` where it is
    installed), keep each test file on one worker so that its module fixtures (a killed
    and resumed run, a smoke run of a scene) are made once, and the files that read the
    shared smoke results folder together, so that the whole smoke level runs once."""
    shared = {item.module.__name__ for item in items if "smoke_results" in getattr(item, "fixturenames", ())}
    for item in items:
        name = item.module.__name__
        item.add_marker(pytest.mark.xdist_group("smoke_results" if name in shared else name))


def pytest_configure(config):
    config.addinivalue_line("markers", "xdist_group(name): tests that pytest-xdist runs on one worker")
