"""Reliability (issue 9): repeated kill -9 at random moments, a sweep resumed after the
driver was killed, the blow-up guard on scenes with one defect each (wall gap, too
large a step, overlapping grains), the grain balance of every scenario's run file
against independent counts, the bottom share at half the step, and the energy budget
of the Hertz-Mindlin law.

Real YADE processes, one at a time; wall times on the shared 2-core machine
(docs/RELIABILITY.md, "Tests and their cost"): about 2-3 min in all.
"""
import glob
import json
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from analysis import io
from silolib.params import params_for_level

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
SCENE = os.path.join(REPO, "tests", "yade_guard_scene.py")
ENERGY_SCENE = os.path.join(REPO, "tests", "yade_energy_scene.py")
SCENARIOS = ("pea_silo", "soybean_silo", "silo_bottoms_2d", "vibrating_silo")
# the cheapest smoke run (6-7 CPU s; phases pour_0, pour_1, rest, discharge)
CRASH_SCENARIO = "vibrating_silo"


def _env(**extra):
    e = dict(os.environ, OMP_NUM_THREADS="1", **extra)
    e.pop("YADE_BATCH", None)
    return e


def script(name):
    return os.path.join(REPO, "yade_scripts", f"{name}.py")


def run_scene(mode, out, timeout=120):
    return subprocess.run(["nice", "-n", "10", LAUNCHER, "-n", "-x", SCENE, mode, str(out)],
                          capture_output=True, text=True, timeout=timeout, env=_env(), cwd=REPO)


def scene_file(out):
    """The scene's run file (the one .h5 in its run folder)."""
    (path,) = glob.glob(os.path.join(str(out), "pea_silo", "runs", "*.h5"))
    return path


def error_lines(stderr):
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def refused_scene(mode, out):
    """Run the guard scene ``mode`` into ``out``: it must stop with exit 2, one ``error:``
    line (returned with the result) and no run file."""
    res = run_scene(mode, out)
    assert res.returncode == 2, res.stderr[-2000:]
    (err,) = error_lines(res.stderr)
    assert not glob.glob(str(out / "pea_silo" / "runs" / "*.h5"))
    return res, err


def assert_nothing_looks_complete(run_dir, final):
    """No final-named file; every leftover temporary (``.*.part``) is refused by the reader."""
    assert not os.path.exists(final), f"{final} exists after a kill"
    assert not io.is_complete(final)
    for part in glob.glob(os.path.join(run_dir, ".*.part")):
        with pytest.raises(io.RunFileError):
            io.read_run(part)
    assert not glob.glob(os.path.join(run_dir, "*.h5"))   # readers glob *.h5: nothing to pick up


def assert_grain_balance(rec):
    """The run file's grain balance closes: created = in scene + discharged + removed on
    purpose + left before counting, and the discharged count is that of the exit log."""
    bal = rec.attrs["grain_balance"]
    accounted = bal["in_scene"] + bal["discharged"] + bal["removed"] + bal["left_uncounted"]
    assert bal["discharged"] == len(rec.fields["exit_mass"].data)
    assert bal["discharged"] > 0 and bal["in_scene"] >= 0
    assert rec.attrs["grain_balance_ok"] is True, bal
    assert bal["created"] == accounted, bal


# ---- 1. crash safety, repeated ----------------------------------------------------------

class Watched:
    """A YADE run whose progress lines (stderr) are followed in a thread."""

    def __init__(self, scenario, out):
        self.proc = subprocess.Popen(["nice", "-n", "10", LAUNCHER, "-n", "-x", script(scenario), "--level", "smoke",
                                      "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True, env=_env(SILO_PROGRESS_S="0.2"), cwd=REPO)
        self.phase = None
        self.lines = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line)
            m = re.match(r"\[\w+ [0-9a-f]{8}\] (\w+): t=", line)
            if m:
                self.phase = m.group(1)

    def wait_phase(self, name, timeout=120):
        t0 = time.time()
        while self.phase != name:
            assert self.proc.poll() is None, f"run ended before phase {name}: {''.join(self.lines)[-1500:]}"
            assert time.time() - t0 < timeout, f"phase {name} not reached in {timeout} s"
            time.sleep(0.02)

    def kill(self):
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        self._t.join(timeout=10)


def test_kill_9_repeatedly_at_random_moments_then_rerun_finishes(tmp_path):
    """kill -9 during filling, at rest and during discharge (random delays into each phase
    from a seeded RNG) and while the run file is being written; after each kill nothing
    looks complete; the rerun after the last kill finishes with a complete file."""
    s = CRASH_SCENARIO
    rng = random.Random(20261213)
    run_dir = tmp_path / s / "runs"
    final = str(run_dir / f"{params_for_level(s, 'smoke').state_id}.h5")
    killed_in = []
    for phase, max_delay in (("pour_1", 1.5), ("rest", 1.5), ("discharge", 2.5)):
        w = Watched(s, tmp_path)
        w.wait_phase(phase)
        time.sleep(rng.uniform(0.0, max_delay))
        assert w.proc.poll() is None, "the run ended before the kill"
        at = w.phase
        w.kill()
        killed_in.append(at)
        assert_nothing_looks_complete(str(run_dir), final)
    assert killed_in[0].startswith("pour") and killed_in[1] in ("rest", "discharge") and killed_in[2] == "discharge"
    # while writing: kill as soon as a new temporary run file appears (the write takes ~40 ms)
    before = set(glob.glob(str(run_dir / ".*.part")))
    w = Watched(s, tmp_path)
    t0 = time.time()
    caught = None
    while w.proc.poll() is None and time.time() - t0 < 120:
        new = set(glob.glob(str(run_dir / ".*.part"))) - before
        if new:
            os.kill(w.proc.pid, signal.SIGKILL)
            caught = new
            break
        time.sleep(0.0005)
    w.proc.wait()
    assert caught, "the run ended without its temporary file being seen; " + "".join(w.lines)[-1500:]
    assert_nothing_looks_complete(str(run_dir), final)
    # rerun: finishes, complete, and is picked up by the readers
    res = subprocess.run(["nice", "-n", "10", LAUNCHER, "-n", "-x", script(s), "--level", "smoke", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, env=_env(), cwd=REPO)
    assert res.returncode == 0, res.stderr[-2000:]
    assert io.is_complete(final, s)
    assert glob.glob(str(run_dir / "*.h5")) == [final]
    rec = io.read_run(final, scenario=s)
    assert rec.completed and rec.attrs["n_grains_bed"] > 0


# ---- 2. a sweep resumes where it stopped ----------------------------------------------------

def test_driver_sweep_resumes_after_kill(tmp_path):
    """run_all's driver on the 3-row silo_bottoms_2d smoke table at -j1: killed (process
    group: driver and its YADE job) once the first run file is complete; the rerun keeps
    that file (same inode and mtime), says it is stored, and finishes the other two."""
    s = "silo_bottoms_2d"
    cmd = [sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--only", s, "-j", "1",
           "--out", str(tmp_path)]
    run_dir = tmp_path / s / "runs"
    drv = subprocess.Popen(["nice", "-n", "10"] + cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           env=_env(), cwd=REPO, start_new_session=True)
    t0 = time.time()
    done = []
    try:
        while not done:
            assert drv.poll() is None, drv.stdout.read()[-3000:]
            assert time.time() - t0 < 240, "first run not complete after 240 s"
            done = [f for f in glob.glob(str(run_dir / "*.h5")) if io.is_complete(f, s)]
            time.sleep(0.2)
    finally:
        try:
            os.killpg(drv.pid, signal.SIGKILL)
        except ProcessLookupError:   # the driver ended on its own (the assertion above says why)
            pass
        drv.wait()
    assert len(done) == 1, done
    first = done[0]
    st = os.stat(first)
    time.sleep(0.5)
    assert [f for f in glob.glob(str(run_dir / "*.h5")) if io.is_complete(f, s)] == [first]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=_env(), cwd=REPO)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "3 runs" in res.stdout and "1 already complete" in res.stdout, res.stdout[:2000]
    st2 = os.stat(first)
    assert (st2.st_ino, st2.st_mtime_ns, st2.st_size) == (st.st_ino, st.st_mtime_ns, st.st_size)
    files = glob.glob(str(run_dir / "*.h5"))
    assert len(files) == 3 and all(io.is_complete(f, s) for f in files)
    recs = [io.read_run(f, scenario=s) for f in files]
    assert sorted(r.params["bottom"] for r in recs) == ["double", "flat", "hopper"]
    for r in recs:                      # silo_bottoms_2d's grain balance (issue 9, item 3)
        assert_grain_balance(r)


# ---- 3. blow-up and nonsense detection ------------------------------------------------------

def test_control_scenes_complete(tmp_path):
    """The scenes without their defect finish: the guard does not fire on sound runs."""
    for mode in ("ok", "stack"):
        out = tmp_path / mode
        res = run_scene(mode, out)
        assert res.returncode == 0, res.stderr[-2000:]
        assert not error_lines(res.stderr) and "FIRST_OUTSIDE" not in res.stderr
        rec = io.read_run(scene_file(out))
        assert rec.attrs["scene_mode"] == mode and rec.attrs["grain_balance_ok"] is True


def test_leak_through_wall_gap_caught_within_bounded_steps(tmp_path):
    res, err = refused_scene("leak", tmp_path)
    first = re.search(r"FIRST_OUTSIDE iter=(\d+) id=(\d+)", res.stderr)
    m = re.search(r"grain (\d+) escaped the walls at t=\S+ s \(iter (\d+)\): position \(([-\d.e]+), ([-\d.e]+), "
                  r"([-\d.e]+)\) m outside the box", err)
    assert first and m, err
    assert float(m.group(3)) > 0.10                      # where: beyond the x = 0.10 m wall
    delay = int(m.group(2)) - int(first.group(1))
    hook, period = 10, 5                                 # the scene's hook period and guard period
    assert 0 <= delay <= hook * period, f"caught {delay} steps after the first grain left"


def test_too_large_time_step_caught_with_where(tmp_path):
    res, err = refused_scene("big_dt", tmp_path)
    m = re.search(r"blow-up at t=\S+ s \(iter (\d+)\)", err)
    assert m and int(m.group(1)) <= 200, err           # 4 x sqrt(m/kn): a few tens of steps
    assert re.search(r"fastest grain \d+ at \(\S+, \S+, \S+\) m|bodies \d+ and \d+ overlap|grain \d+", err), err


def test_overlapping_initial_grains_caught_at_first_step(tmp_path):
    res, err = refused_scene("overlap", tmp_path)
    m = re.search(r"\(iter (\d+)\): largest overlap/radius (\S+) exceeds .* bodies (\d+) and (\d+) overlap by \S+ "
                  r"at \(([-\d.e]+), ", err)
    assert m, err
    assert int(m.group(1)) == 1 and float(m.group(2)) == pytest.approx(1.0, abs=0.05)
    assert {int(m.group(3)), int(m.group(4))} == {10, 11}   # the two grains created overlapping (after 10 facets)
    assert float(m.group(5)) == pytest.approx(0.02 + 1.25e-3, abs=1e-4)   # contact point between them


def test_grain_through_closed_bottom_caught_before_outlet_opens(tmp_path):
    """Before the outlet opens no grain may reach the exit level: one that does went
    through the closed lid or a wall (here: a floor that ends inside the box)."""
    res, err = refused_scene("hole", tmp_path)
    m = re.search(r"grain (\d+) left the silo before the outlet opened .*position \(([-\d.e]+), ([-\d.e]+), "
                  r"([-\d.e]+)\) m, below the exit level", err)
    assert m, err
    assert 0.05 < float(m.group(2)) < 0.10 and float(m.group(4)) < -5e-3   # where: past the floor's end


def test_lost_grain_refused_unregistered_flagged(tmp_path):
    """A grain erased behind the bookkeeping: finish() refuses (exit 2, no file), naming
    it.  Grains tracked without Outflow.add: the file is kept but flagged."""
    res, err = refused_scene("lost", tmp_path / "lost")
    assert "grain balance does not close: created 16" in err and "(ids 13)" in err
    res = run_scene("unregistered", tmp_path / "unreg")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "WARNING: grain balance does not close" in res.stderr
    rec = io.read_run(scene_file(tmp_path / "unreg"))
    assert rec.attrs["grain_balance_ok"] is False and rec.attrs["grain_balance"]["created"] == 0


# ---- 4. mass balance of every scenario ----------------------------------------------------
# silo_bottoms_2d: checked on the three files of test_driver_sweep_resumes_after_kill;
# pea_silo: in tests/test_yade_spine.py::test_smoke_run_complete_and_no_listener.

def independent_counts(rec, scenario):
    """(created, in scene, discharged) of a run file counted without Outflow's
    bookkeeping: created from the run's parameters, in scene from the stored final
    positions, discharged from the stored exit log."""
    f, a = rec.fields, rec.attrs
    discharged = len(f["exit_mass"].data)
    if scenario == "soybean_silo":
        # the planned clump count (params, the clump template's mass) was poured in full,
        # and every clump was in the scene when the outlet opened
        planned = int(round(a["sector_fraction"] * rec.params["grain_mass_kg"] / a["clump_mass_template_kg"]))
        assert a["fill_complete"] is True
        assert len(f["initial_positions"].data) == a["n_clumps"] == planned
        # final_positions: every clump still in the scene (in the silo or falling below it)
        return planned, len(f["final_positions"].data), discharged
    # vibrating_silo: the n_grains of the parameters, all in the box at the end of the pour
    # and at the opening; final_positions keeps the grains above the bottom plane only
    n = rec.params["n_grains"]
    assert len(f["fill_positions"].data) == len(f["initial_positions"].data) == n
    return n, len(f["final_positions"].data), discharged


@pytest.mark.parametrize("scenario", [
    "soybean_silo",
    "vibrating_silo",
])
def test_every_scenario_records_a_closed_grain_balance(tmp_path, scenario):
    """The stored grain balance agrees with counts made without it, and those close on
    their own: created = in scene + discharged (nothing is removed on purpose or leaves
    before the opening in these two scenes)."""
    res = subprocess.run(["nice", "-n", "10", LAUNCHER, "-n", "-x", script(scenario), "--level", "smoke",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=300, env=_env(), cwd=REPO)
    assert res.returncode == 0, res.stderr[-2000:]
    (path,) = glob.glob(str(tmp_path / scenario / "runs" / "*.h5"))
    rec = io.read_run(path, scenario=scenario)
    bal = rec.attrs["grain_balance"]
    created, in_scene, discharged = independent_counts(rec, scenario)
    assert discharged > 0 and bal["removed"] == bal["left_uncounted"] == 0, bal
    assert bal["created"] == created and bal["discharged"] == discharged, bal
    if scenario == "soybean_silo":
        assert bal["in_scene"] == in_scene and created == in_scene + discharged, bal
    else:
        # grains below the bottom plane, still falling to the exit level, are in the scene
        # but not in final_positions: a handful (5-6 in the smoke runs) at most 10 % of all
        assert 0 <= bal["in_scene"] - in_scene <= 0.1 * created, (bal, in_scene)
        assert created == bal["in_scene"] + discharged, bal
    assert_grain_balance(rec)


# ---- 5. numerical stability: half the time step -----------------------------------------

def _half_timestep_module():
    import importlib.util
    spec = importlib.util.spec_from_file_location("half_timestep", os.path.join(REPO, "benchmarks", "half_timestep.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("scenario, tol", [
    # measured (docs/RELIABILITY.md): f/2 vs f -1.5 %, another seed at f -0.3 %; tolerance ~3x that.
    # (vibrating_silo: +0.6 % / -0.5 %, in the benchmark only: its smoke box shows no Janssen
    # redirection, the share is ~1, a weaker check for 20 more CPU s)
    ("silo_bottoms_2d", 0.05),
])
def test_static_bottom_share_unchanged_at_half_timestep(tmp_path, scenario, tol):
    """Downward force of the grains on the bottom / bed weight, averaged over the rest
    phase before the outlet opens, at the level's step fraction f and at f/2.  Only the
    static headline is tested: discharge rates over a smoke window differ by a few % between
    f and f/2 and by as much between seeds (chaotic), see benchmarks/half_timestep.py."""
    ht = _half_timestep_module()
    row, _, _ = ht.CASES[scenario]
    f = params_for_level(scenario, "smoke", {k: str(v) for k, v in row.items()}).timestep_fraction
    full, _ = ht.run(scenario, dict(row, timestep_fraction=f), str(tmp_path))
    half, _ = ht.run(scenario, dict(row, timestep_fraction=f / 2), str(tmp_path))
    a, b = ht.headlines(scenario, full), ht.headlines(scenario, half)
    assert b["dt_mean"] == pytest.approx(a["dt_mean"] / 2, rel=0.02)   # the step really was halved
    assert 0.3 < a["static"] < 1.2                                    # a force share, not noise
    assert b["static"] == pytest.approx(a["static"], rel=tol)


# ---- 6. energy budget of the Hertz-Mindlin law ------------------------------------------

def energy_residual(case, dt_fraction):
    res = subprocess.run(["nice", "-n", "10", LAUNCHER, "-n", "-x", ENERGY_SCENE, case, str(dt_fraction)],
                         capture_output=True, text=True, timeout=180, env=_env(), cwd=REPO)
    assert res.returncode == 0, res.stderr[-2000:]
    (line,) = [ln for ln in res.stdout.splitlines() if ln.startswith("ENERGY ")]
    return json.loads(line[len("ENERGY "):])


def test_hertz_mindlin_energy_residual_is_first_order_in_the_step():
    """One sphere dropped 50 mm on a facet (tests/yade_energy_scene.py bounce): the
    budget gravity work + kinetic + elastic + dissipated does not close, the law's
    dissipation overcounts (residual > 0), and the residual halves when the step halves
    (first order in the step; measured +14.0 % at 0.25 and +6.5 % at 0.125 of the
    Rayleigh step, docs/RELIABILITY.md).  Bounds: the residual at 0.25 within
    5-25 %, the ratio of the two within 0.35-0.65 (first order: 0.5)."""
    coarse, fine = energy_residual("bounce", 0.25), energy_residual("bounce", 0.125)
    assert fine["n_steps"] == pytest.approx(2 * coarse["n_steps"], rel=1e-3)   # the step really halved
    assert coarse["terms"]["gravWork"] < 0 and coarse["terms"]["normDampDissip"] > 0
    assert 0.05 < coarse["residual_rel"] < 0.25, coarse
    assert 0.35 < fine["residual_rel"] / coarse["residual_rel"] < 0.65, (coarse["residual_rel"], fine["residual_rel"])
