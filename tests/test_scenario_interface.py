"""The scenario interface is "add files": a toy fifth scenario, added to a copy of the
checkout, runs, is analysed, drawn and listed in the report without editing any
existing file; and no generic module names a scenario."""
import filecmp
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from analysis import scenario as api
from silolib.params import scenarios

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOY = os.path.join(REPO, "tests", "toy_scenario")
GENERIC = ("yade_scripts/driver.py", "analysis/pipeline.py", "analysis/report.py", "analysis/speed_error.py")
TOY_FILES = {"params_toy.py": "silolib/params/toy.py", "scene_toy.py": "yade_scripts/toy.py",
             "analysis_toy.py": "analysis/toy.py", "figures_toy.py": "analysis/figures/toy.py",
             "toy.smoke.table": "yade_scripts/tables/toy.smoke.table"}


def _tracked_files():
    out = subprocess.run(["git", "-C", REPO, "ls-files"], capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout: cannot list the tracked files")
    return [f for f in out.stdout.split() if os.path.exists(os.path.join(REPO, f))]


def test_no_generic_module_names_a_scenario():
    for rel in GENERIC:
        text = open(os.path.join(REPO, rel)).read()
        for s in scenarios():
            assert s not in text, f"{rel} names the scenario {s}"
        for word in ("pea", "soybean", "bottoms", "vibrating"):
            assert not re.search(rf"\b{word}", text), f"{rel} names {word!r}"


def test_every_scenario_implements_the_interface():
    for s in scenarios():
        mod = api.analysis_module(s)
        assert mod is not None, s
        assert mod.HEADLINES and mod.PAPER
        for k, v in mod.PAPER.items():
            assert v.source, (s, k)


def test_only_figures_and_pipeline_import_figures():
    imports = re.compile(r"^\s*(from\s+(analysis\.figures|\.figures|\.\s+import\s+figures)|import\s+analysis\.figures)"
                         r"|import_module\(.*figures", re.M)
    for name in sorted(os.listdir(os.path.join(REPO, "analysis"))):
        if not name.endswith(".py") or name == "pipeline.py":
            continue
        text = open(os.path.join(REPO, "analysis", name)).read()
        assert not imports.search(text), f"analysis/{name} imports analysis.figures"


def test_toy_fifth_scenario_is_only_new_files(tmp_path):
    tracked = _tracked_files()
    copy = tmp_path / "checkout"
    for rel in tracked:
        dst = copy / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO, rel), dst)
    for src, rel in TOY_FILES.items():
        assert not (copy / rel).exists(), f"{rel} exists already: the toy would overwrite a file"
        shutil.copy2(os.path.join(TOY, src), copy / rel)
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--only", "toy",
                          "--out", str(out), "-j", "2"], cwd=copy, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    summary = json.load(open(out / "toy" / "summary.json"))
    assert summary["n_runs"] == 2 and summary["level"] == "smoke"
    # free fall from rest for 0.1 s (no contact: the spheres start 0.2 m up): 2 (h0 - h)/t^2 = g
    assert summary["gravity_m_s2"] == pytest.approx(9.81, rel=0.01)
    assert summary["report"][0]["verdict"] == "reproduced"
    assert (out / "toy" / "figures" / "toy_height.png").stat().st_size > 0
    report = (out / "REPORT.md").read_text()
    assert "## toy" in report and "acceleration of the falling spheres" in report
    for rel in tracked:      # no existing file was edited by adding or running the toy
        assert filecmp.cmp(os.path.join(REPO, rel), copy / rel, shallow=False), rel
