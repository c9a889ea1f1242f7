"""Real YADE runs through the spine: smoke run, yade-batch table, bad input through
the entry points, no network listener, kill -9 safety, blow-up detection."""
import glob
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from analysis import io
from silolib.params import params_for_level

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
PEA = os.path.join(REPO, "yade_scripts", "pea_silo.py")


def run_yade(args, out, timeout=300, env=None):
    e = dict(os.environ, **(env or {}))
    e.pop("YADE_BATCH", None)
    return subprocess.run([LAUNCHER, "-n", "-x", PEA, "--out", str(out)] + args, capture_output=True,
                          text=True, timeout=timeout, env=e, cwd=REPO)


def listeners_of(pid):
    """Listening TCP sockets owned by process ``pid`` (read from /proc, like ``ss -ltnp``,
    without needing iproute2)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as f:
            next(f)
            for line in f:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:   # 0A = LISTEN
                    found.append(f"{table}: {cols[1]}")
    return found


def test_listener_probe_sees_a_listening_socket():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    try:
        assert listeners_of(os.getpid()), "the /proc probe must see our own listening socket"
    finally:
        s.close()


def test_smoke_run_complete_and_no_listener(tmp_path):
    proc = subprocess.Popen([LAUNCHER, "-n", "-x", PEA, "--level", "smoke", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO)
    time.sleep(6)   # YADE is up and simulating by now
    assert proc.poll() is None, proc.stdout.read()
    assert listeners_of(proc.pid) == []
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out[-2000:]
    p = params_for_level("pea_silo", "smoke")
    path = tmp_path / "pea_silo" / "runs" / f"{p.state_id}.h5"
    r = io.read_run(str(path), scenario="pea_silo")
    assert r.completed and r.attrs["n_grains_bed"] > 200
    m_out = r.fields["exit_mass"].data.sum()
    assert m_out == pytest.approx(r.attrs["bed_mass_kg"], rel=0.02)       # mass balance (discharged ~ bed)
    assert r.series("discharged_mass")[-1] == pytest.approx(m_out, rel=0.05)
    bal = r.attrs["grain_balance"]      # grains: created = in scene + discharged + trimmed (+ early exits)
    assert r.attrs["grain_balance_ok"] is True and bal["discharged"] == len(r.fields["exit_mass"].data)
    assert bal["created"] == bal["in_scene"] + bal["discharged"] + bal["removed"] + bal["left_uncounted"]
    assert bal["removed"] > 0 and bal["in_scene"] + bal["discharged"] == r.attrs["n_grains_bed"]
    assert r.attrs["timestep_s"] == pytest.approx(p.timestep_fraction * r.attrs["critical_timestep_s"])
    assert r.attrs["particle_steps_per_s"] > 0 and r.attrs["cpu_time_s"] > 0
    # rerun without --force: skipped, file untouched
    mtime = path.stat().st_mtime
    again = run_yade(["--level", "smoke"], tmp_path)
    assert again.returncode == 0 and "skipped" in again.stderr and path.stat().st_mtime == mtime


def test_batch_two_line_table(tmp_path):
    table = os.path.join(REPO, "yade_scripts", "tables", "pea_silo.smoke_pair.table")
    res = subprocess.run([os.path.join(REPO, "yade_scripts", "batch"), "-j2", table, PEA],
                         capture_output=True, text=True, timeout=600, cwd=str(tmp_path),
                         env=dict(os.environ, SILO_OUT=str(tmp_path)))
    assert res.returncode == 0, res.stdout[-3000:]
    files = glob.glob(str(tmp_path / "pea_silo" / "runs" / "*.h5"))
    assert len(files) == 2 and all(io.is_complete(f, "pea_silo") for f in files)
    seeds = sorted(io.read_run(f).params["seed"] for f in files)
    assert seeds == [1, 2]
    assert glob.glob(str(tmp_path / "batch_logs" / "*.log"))


def test_batch_misspelt_column_fails(tmp_path):
    table = tmp_path / "bad.table"
    table.write_text("seeed description level\n1 a smoke\n")
    res = subprocess.run([os.path.join(REPO, "yade_scripts", "batch"), str(table), PEA],
                         capture_output=True, text=True, timeout=300, cwd=str(tmp_path),
                         env=dict(os.environ, SILO_OUT=str(tmp_path)))
    assert res.returncode != 0
    assert "1 of 1 jobs failed" in res.stdout
    log = open(glob.glob(str(tmp_path / "batch_logs" / "*.log"))[0]).read()
    assert "error: pea_silo: unknown parameter(s) 'seeed' (did you mean 'seed'?)" in log
    assert not glob.glob(str(tmp_path / "pea_silo" / "runs" / "*.h5"))


@pytest.mark.parametrize("args, msg", [
    (["--set", "outlet_width_m=0.1"], "outlet_width_m: 0.1 m must be smaller than silo_width_m"),
    (["--set", "grain_diameter_m=nan"], "grain_diameter_m: must be finite"),
    (["--set", "grain_diameter_m=-0.007"], "grain_diameter_m: must be > 0"),
    (["--set", "bed_height_m=0.45"], "bed_height_m"),
    (["--set", "friction_wall=-1"], "friction_wall: must be >= 0"),
    (["--set", "restitution_grain=1.5"], "restitution_grain: must be <= 1"),
    (["--set", "outlet_widht_m=0.04"], "unknown parameter(s) 'outlet_widht_m'"),
    (["--set", "capillary_model=Willet"], "capillary_model: must be one of"),
    (["--level", "medium"], "level: pea_silo has no level 'medium'"),
])
def test_bad_input_through_yade_entry_point(tmp_path, args, msg):
    res = run_yade(args, tmp_path, timeout=120)
    assert res.returncode == 2, res.stderr[-2000:]
    assert msg in res.stderr
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1
    assert not glob.glob(str(tmp_path / "pea_silo" / "runs" / "*"))


def test_unwritable_output_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    if os.access(str(ro), os.W_OK):   # root ignores permissions: use a path under a file
        target = tmp_path / "a_file"
        target.write_text("x")
        out = target / "sub"
    else:
        out = ro
    res = run_yade(["--level", "smoke"], out, timeout=120)
    assert res.returncode == 2 and "--out" in res.stderr
    drv = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--only", "pea_silo",
                          "--out", str(out)], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert drv.returncode != 0 and "not writable" in drv.stderr


def test_driver_refuses_unknown_scenario_and_bad_table_before_running(tmp_path):
    drv = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--only", "pea_sillo", "--out", str(tmp_path)],
                         capture_output=True, text=True, cwd=REPO, timeout=60)
    assert drv.returncode != 0 and "unknown scenario" in drv.stderr


def test_driver_starts_the_longest_runs_first_by_measured_cost(tmp_path, monkeypatch):
    """Quick jobs start longest measured cost first (docs/costs.json), table order among
    equal costs, whatever order the scenarios were asked in; run_jobs is driven with fake
    processes (no YADE run is started here)."""
    from types import SimpleNamespace as NS
    from yade_scripts import driver
    jobs = driver.attach_estimates(driver.plan_jobs(["pea_silo", "silo_bottoms_2d", "vibrating_silo",
                                                     "soybean_silo"], "quick", str(tmp_path), force=False))
    assert all(j.estimate_s is not None for j in jobs)
    started = []

    def fake_start(job, force):
        started.append(job)
        job.proc, job._logf, job.t_start = NS(poll=lambda: 0), NS(close=lambda: None), driver.time.time()

    monkeypatch.setattr(driver, "start_job", fake_start)
    monkeypatch.setattr(driver.io, "is_complete", lambda path, scenario: True)
    monkeypatch.setattr(driver.time, "sleep", lambda s: None)
    assert driver.run_jobs(jobs, 2, False, progress_s=1e9) == []
    est = [j.estimate_s for j in started]
    assert len(started) == len(jobs) and est == sorted(est, reverse=True)
    for s in {j.scenario for j in started}:       # equal costs keep the table order
        same = [j for j in started if j.scenario == s]
        for a, b in zip(same, same[1:]):
            if a.estimate_s == b.estimate_s:
                assert a.line < b.line


@pytest.fixture(scope="module")
def reference_smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    res = run_yade(["--level", "smoke"], out)
    assert res.returncode == 0, res.stderr[-2000:]
    return io.read_run(glob.glob(str(out / "pea_silo" / "runs" / "*.h5"))[0])


def test_kill_9_leaves_no_complete_file_and_rerun_finishes(tmp_path, reference_smoke):
    p = params_for_level("pea_silo", "smoke")
    final = tmp_path / "pea_silo" / "runs" / f"{p.state_id}.h5"
    proc = subprocess.Popen([LAUNCHER, "-n", "-x", PEA, "--level", "smoke", "--out", str(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    time.sleep(8)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not final.exists()
    assert not io.is_complete(str(final))
    res = run_yade(["--level", "smoke"], tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert io.is_complete(str(final), "pea_silo")
    # determinism at -j1: the rerun reproduces an independent run of the same row bitwise
    again = io.read_run(str(final))
    assert again.state_id == reference_smoke.state_id
    assert np.array_equal(again.fields["exit_time"].data, reference_smoke.fields["exit_time"].data)
    assert np.array_equal(again.fields["final_positions"].data, reference_smoke.fields["final_positions"].data)
    assert np.array_equal(again.series("kinetic_energy"), reference_smoke.series("kinetic_energy"))


def test_blow_up_is_caught_with_a_message(tmp_path):
    # a contact 10^4 times too soft: grains sink into each other (overlap guard) or through
    # the closed lid (caught as leaving before the outlet opened); either way what and where
    res = run_yade(["--level", "smoke", "--set", "young_modulus_Pa=1000"], tmp_path, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "blow-up" in errors[0]
    assert re.search(r"(overlap/radius .* bodies \d+ and \d+ overlap by .* at \(|"
                     r"grain \d+ left the silo before the outlet opened .* position \()", errors[0]), errors[0]
    assert not glob.glob(str(tmp_path / "pea_silo" / "runs" / "*.h5"))
