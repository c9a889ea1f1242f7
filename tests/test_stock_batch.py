"""Every parameter table runs under Debian's stock ``yade-batch`` (not only under the
wrapper ``yade_scripts/batch``): the first row of each table starts and exits 0 with
``SILO_MAX_STEPS`` cutting each phase short, and a misspelt column is named in that
job's log.  Stock yade-batch listens on 0.0.0.0:9080 while it runs, so it runs inside
a private network namespace (``unshare -rn``): nothing listens on a routable address."""
import glob
import os
import shutil
import subprocess

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = sorted(glob.glob(os.path.join(REPO, "yade_scripts", "tables", "*.table")))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
BATCH = shutil.which("yade-batch")
UNSHARE = shutil.which("unshare")

pytestmark = pytest.mark.skipif(BATCH is None or UNSHARE is None,
                                reason="needs Debian's yade-batch and unshare (util-linux)")


def _first_row_table(src, dst, edit=None):
    lines = [l for l in open(src) if l.strip() and not l.lstrip().startswith("#")]
    text = lines[0] + lines[1]
    if edit:
        text = edit(text)
    with open(dst, "w") as f:
        f.write(text)
    return dst


def _scenario_of(table):
    return os.path.basename(table).split(".")[0]


def _batch(tables_dir, table, script, out, logs):
    env = dict(os.environ, SILO_OUT=str(out), SILO_MAX_STEPS="30", OMP_NUM_THREADS="1")
    return subprocess.run([UNSHARE, "-rn", BATCH, "--executable", LAUNCHER, "--log", str(logs / "%.@.log"),
                           "-j", "1", str(table), script], cwd=tables_dir, env=env, capture_output=True,
                          text=True, timeout=600)


def test_every_table_starts_its_first_row_under_stock_yade_batch(tmp_path):
    failed = []
    for src in TABLES:
        name = os.path.basename(src)
        t = _first_row_table(src, tmp_path / name)
        script = os.path.join(REPO, "yade_scripts", f"{_scenario_of(src)}.py")
        logs = tmp_path / f"logs_{name}"
        logs.mkdir()
        res = _batch(tmp_path, t, script, tmp_path / "out", logs)
        if res.returncode != 0 or "FAILED" in res.stdout or "done" not in res.stdout:
            log = "".join(open(p).read()[-800:] for p in glob.glob(str(logs / "*.log")))
            failed.append(f"{name}: rc {res.returncode}\n{res.stdout[-600:]}\n{log}")
    assert not failed, "\n\n".join(failed)


def test_misspelt_column_is_named_in_the_job_log(tmp_path):
    src = os.path.join(REPO, "yade_scripts", "tables", "vibrating_silo.smoke.table")
    t = _first_row_table(src, tmp_path / "bad.table", lambda s: s.replace("orifice_diameter_m", "orifice_diametre_m", 1))
    logs = tmp_path / "logs"
    logs.mkdir()
    res = _batch(tmp_path, t, os.path.join(REPO, "yade_scripts", "vibrating_silo.py"), tmp_path / "out", logs)
    assert "FAILED" in res.stdout          # stock yade-batch itself exits 0 when a job fails
    log = "".join(open(p).read() for p in glob.glob(str(logs / "*.log")))
    assert "unknown parameter(s) 'orifice_diametre_m'" in log and "did you mean 'orifice_diameter_m'" in log
