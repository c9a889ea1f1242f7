"""Checkpoint and resume (yade_scripts/common/checkpoint.py, the runner's phase loop;
docs/CHECKPOINTS.md) and threads per job.

Without YADE: the state tree (capture and in-place restore), the state file's unpickler,
the checkpoint folder (writing, pruning, checks, fallback to the previous checkpoint,
refusals that stop the run).

With YADE, one smoke row per contact law (tests/checkpoint_runs.py): the row is killed
with SIGKILL after its second checkpoint, rerun (it resumes), killed again after two
checkpoints of its discharge, rerun to the end; then

* bit for bit: the finished file equals the file of an uninterrupted run that wrote a
  checkpoint at the two resume steps and continued from it in the same process (the
  resumed run's replay restored every piece of state the run needs);
* the finished file's samples before the first resume equal the uninterrupted run's;
* every headline (and the discharged mass, count, duration and mean rate) is within the
  tolerance measured for that row (YADE's load is not bitwise transparent,
  docs/CHECKPOINTS.md; docs/checkpoint_resume.json, made by
  benchmarks/checkpoint_resume.py tolerance);
* the checkpoints are gone and a rerun skips.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from silolib.params import params_for_level  # noqa: E402
from tests import checkpoint_runs as cr  # noqa: E402
from yade_scripts.common import checkpoint as ckpt  # noqa: E402

TOLERANCES = os.path.join(REPO, "docs", "checkpoint_resume.json")
#: wall seconds between two checkpoints in the kill tests (tiny: many checkpoints per smoke run)
TEST_PERIOD_S = {"linear_vibrating": 0.5, "capillary_pea": 1.0, "clumps_soybean": 1.0}


# ---------------------------------------------------------------------------------------------
# the state tree
# ---------------------------------------------------------------------------------------------
class Bookkeeping:
    def __init__(self, ids):
        self.grain_ids = set(ids)
        self.exits = []
        self.cross_time = {}
        self.counting = False
        self.callback = print          # wiring: not saved, left as it is


class Rule:
    def __init__(self, book):
        self.book = book
        self.last_exit_s = 0.0


def test_restore_is_in_place_and_keeps_aliases():
    book = Bookkeeping(range(1000, 1300, 7))
    rule = Rule(book)
    shared = [1, 2]
    rng = np.random.default_rng(3)
    rng.random(5)
    root = dict(book=book, rule=rule, lists=[shared, shared], array=np.arange(3.0), rng=rng, box=((0, 1), (2, 3)))
    tree = ckpt.loads(ckpt.dumps(ckpt.capture(root)))
    expected_next = rng.random()
    # the run goes on after the checkpoint ...
    book.grain_ids.discard(1000)
    book.exits.append(3.5)
    book.cross_time[7] = 1.0
    rule.last_exit_s = 9.0
    shared.append(5)
    rng.random(10)
    # ... and is put back as it was, in the objects the scene script holds
    again = ckpt.restore(root, tree)
    assert again is root and root["book"] is book and root["rule"] is rule and rule.book is book
    assert 1000 in book.grain_ids and book.exits == [] and book.cross_time == {} and rule.last_exit_s == 0.0
    assert root["lists"][0] is shared and root["lists"][1] is shared and shared == [1, 2]
    assert rng.random() == expected_next
    assert book.callback is print
    assert root["box"] == ((0, 1), (2, 3)) and np.array_equal(root["array"], [0.0, 1.0, 2.0])


def test_restored_sets_iterate_in_the_same_order_whatever_their_history():
    # the outflow scan erases grains in its set's iteration order: two processes that restore
    # the same checkpoint must iterate alike, one whose set lived through a long history and
    # one whose set was just rebuilt by the replayed script
    lived = set(range(5000))
    for i in range(0, 5000, 3):
        lived.discard(i)
    tree = ckpt.loads(ckpt.dumps(ckpt.capture(dict(ids=lived))))
    fresh = dict(ids=set(range(4000, 5000)))
    old = dict(ids=lived)
    ckpt.restore(old, tree)
    ckpt.restore(fresh, tree)
    assert list(old["ids"]) == list(fresh["ids"])


def test_capture_names_what_it_cannot_store():
    class Slotted:
        __slots__ = ("x",)

    with pytest.raises(TypeError, match=r"state\['pour'\]\[0\]: cannot store"):
        ckpt.capture(dict(pour=[Slotted()]))


def test_restore_refuses_a_scene_that_no_longer_matches():
    tree = ckpt.capture(dict(rule=Rule(Bookkeeping([1]))))
    with pytest.raises(ckpt.CheckpointError, match="scene script changed"):
        ckpt.restore(dict(rule=None), tree)


def test_state_file_unpickler_imports_nothing():
    import pickle
    with pytest.raises(pickle.UnpicklingError, match="not plain data"):
        ckpt.loads(pickle.dumps(os.getcwd))


def test_period_must_be_a_number_of_seconds_at_least_zero():
    assert ckpt.period_from("0") == 0.0 and ckpt.period_from("600") == 600.0
    for bad in ("-1", "abc", "nan", "inf", ""):
        with pytest.raises(ValueError, match="--checkpoint-s"):
            ckpt.period_from(bad)


# ---------------------------------------------------------------------------------------------
# the checkpoint folder (the scene file is a stand-in)
# ---------------------------------------------------------------------------------------------
NAMES = ["settle", "relax", "discharge"]


def _store(tmp_path, state_id="0123456789abcdef"):
    return ckpt.Store(str(tmp_path / "checkpoints" / state_id), "toy", state_id,
                      save_scene=lambda p: open(p, "wb").write(b"scene of " + os.path.basename(p).encode() * 50))


def _write(store, kind, index, state=None):
    names = NAMES[:index + 1]
    entry, _ = store.write(kind, index, NAMES[index], ckpt.capture(state or dict(phase=index)),
                           dict(phase_names=names, iter=100 * index, time_s=0.1 * index, settings={}))
    return entry


def test_written_checkpoints_read_back_and_only_two_inside_are_kept(tmp_path):
    s = _store(tmp_path)
    _write(s, ckpt.END, 0)
    _write(s, ckpt.END, 1)
    inside = [_write(s, ckpt.INSIDE, 2, dict(n=k)) for k in range(4)]
    s.prune()
    kept = s.entries()
    assert [(e.kind, e.phase_index) for e in kept] == [("end", 0), ("end", 1), ("inside", 2), ("inside", 2)]
    assert [e.path for e in kept[2:]] == [e.path for e in inside[2:]]
    meta, state = s.read(kept[-1])
    assert meta["state_id"] == s.state_id and meta["phase_names"] == NAMES
    assert ckpt.restore({}, state) == dict(n=3)
    plan, messages = s.plan_resume()
    assert plan.point.path == inside[-1].path and sorted(plan.ends) == [0, 1] and not messages
    assert not [n for n in os.listdir(s.folder) if n.startswith(".tmp-")]


@pytest.mark.parametrize("damage, reason", [("truncate", "truncated"), ("flip", "SHA-256"),
                                            ("meta", "unreadable"), ("state", "SHA-256")])
def test_a_damaged_checkpoint_is_refused_by_name_and_the_previous_one_used(tmp_path, damage, reason):
    s = _store(tmp_path)
    _write(s, ckpt.END, 0)
    older = _write(s, ckpt.INSIDE, 1)
    newest = _write(s, ckpt.INSIDE, 1)
    target = {"truncate": ckpt.SCENE_FILE, "flip": ckpt.SCENE_FILE, "meta": ckpt.META_FILE,
              "state": ckpt.STATE_FILE}[damage]
    path = os.path.join(newest.path, target)
    data = open(path, "rb").read()
    open(path, "wb").write({"truncate": data[:len(data) // 2], "flip": bytes([data[0] ^ 1]) + data[1:],
                            "meta": data[:-7], "state": data[:-1] + bytes([data[-1] ^ 0xFF])}[damage])
    plan, messages = s.plan_resume()
    assert plan.point.path == older.path
    assert any(newest.path in m and "refused" in m and reason in m for m in messages), messages
    assert not os.path.exists(newest.path) and os.path.exists(newest.path + ".refused")   # no longer a candidate


def test_a_missing_phase_end_refuses_the_checkpoint_and_all_damaged_means_from_zero(tmp_path):
    s = _store(tmp_path)
    end0 = _write(s, ckpt.END, 0)
    inside = _write(s, ckpt.INSIDE, 2)         # phase 1's end was never written
    plan, messages = s.plan_resume()
    assert plan.point.path == end0.path
    assert any(inside.path in m and "phase 1 (relax) is missing" in m for m in messages), messages
    open(os.path.join(end0.path, ckpt.SCENE_FILE), "wb").write(b"")
    plan, messages = s.plan_resume()
    assert plan is None and messages[-1] == "no usable checkpoint: the run starts from zero"
    assert s.entries() == []


@pytest.mark.parametrize("field, value, match", [("state_id", "ffffffffffffffff", "state_id"),
                                                 ("schema_version", 0, "schema version 0"),
                                                 ("scenario", "pea_silo", "state_id")])
def test_a_whole_checkpoint_of_another_run_is_an_error_and_nothing_is_moved(tmp_path, field, value, match):
    s = _store(tmp_path)
    entry = _write(s, ckpt.INSIDE, 0)
    mpath = os.path.join(entry.path, ckpt.META_FILE)
    meta = json.load(open(mpath))
    meta[field] = value
    json.dump(meta, open(mpath, "w"))
    with pytest.raises(ckpt.CheckpointError, match=match) as e:
        s.plan_resume()
    assert entry.path in str(e.value)
    assert [x.path for x in s.entries()] == [entry.path]


def test_delete_all_leaves_no_folder(tmp_path):
    s = _store(tmp_path)
    _write(s, ckpt.END, 0)
    os.makedirs(os.path.join(s.folder, ".tmp-000009-inside-p001-relax-123"))   # a write cut by a kill
    s.delete_all()
    assert not os.path.exists(os.path.dirname(s.folder))


# ---------------------------------------------------------------------------------------------
# real runs: kill -9, rerun, compare
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tolerances():
    if not os.path.exists(TOLERANCES):
        pytest.fail(f"{TOLERANCES} missing: run /usr/bin/python3 benchmarks/checkpoint_resume.py tolerance --store")
    return json.load(open(TOLERANCES))["cases"]


@pytest.fixture(scope="module", params=sorted(TEST_PERIOD_S))
def killed_and_resumed(request, tmp_path_factory):
    """The case's row uninterrupted; killed twice and rerun; and reloaded in process at the
    two steps the rerun resumed from."""
    case = request.param
    root = tmp_path_factory.mktemp(case)
    plain = cr.run_row(case, root / "uninterrupted")
    assert plain.returncode == 0, plain.stderr[-2000:]
    period = TEST_PERIOD_S[case]
    killed = root / "killed"
    first = cr.kill_after(case, killed, period_s=period, n=2)
    second = cr.kill_after(case, killed, period_s=period, n=2, phase="discharge")
    final = cr.run_row(case, killed, period_s=period)
    assert final.returncode == 0, final.stderr[-2000:]
    resumed = cr.record(killed, case)
    steps = [r["iter"] for r in resumed.attrs["resumes"]]
    reloaded = cr.run_row(case, root / "reloaded", period_s=period, reload_at=steps)
    assert reloaded.returncode == 0, reloaded.stderr[-2000:]
    return dict(case=case, out=killed, kills=(first, second), stderr=final.stderr,
                uninterrupted=cr.record(root / "uninterrupted", case), resumed=resumed,
                reloaded=cr.record(root / "reloaded", case))


def test_killed_run_resumed_from_the_checkpoints_it_was_killed_after(killed_and_resumed):
    r = killed_and_resumed
    resumes = r["resumed"].attrs["resumes"]
    assert len(resumes) == 2 and not any(x["in_process"] for x in resumes)
    # the newest checkpoint on disk at each kill (a kill during a write leaves a temporary folder only)
    assert [x["checkpoint"] for x in resumes] == [os.path.basename(p) for p in r["kills"]]
    assert resumes[1]["phase"] == "discharge" and resumes[0]["iter"] < resumes[1]["iter"]
    assert "resumed at t =" in r["stderr"]
    assert r["resumed"].completed and r["resumed"].attrs["checkpoints"]["written"] >= 4


def test_resumed_run_is_bitwise_the_run_that_reloaded_at_the_same_steps(killed_and_resumed):
    r = killed_and_resumed
    assert [x["iter"] for x in r["reloaded"].attrs["resumes"]] == [x["iter"] for x in r["resumed"].attrs["resumes"]]
    diffs = cr.differences(r["resumed"], r["reloaded"])
    assert not diffs, f"{r['case']}: the resumed run differs from the in-process reload:\n" + "\n".join(diffs)


def test_resumed_run_before_its_first_checkpoint_is_the_uninterrupted_run(killed_and_resumed):
    r = killed_and_resumed
    t_first = r["resumed"].attrs["resumes"][0]["time_s"]
    assert not cr.prefix_differences(r["uninterrupted"], r["resumed"], t_first)


def test_resumed_run_headlines_within_the_measured_tolerance(killed_and_resumed, tolerances):
    r = killed_and_resumed
    scenario = cr.CASES[r["case"]]["scenario"]
    measured = tolerances[r["case"]]["numbers"]
    got, ref = cr.run_numbers(r["resumed"], scenario), cr.run_numbers(r["uninterrupted"], scenario)
    assert set(got) == set(measured), "headlines changed since the tolerance was measured: measure it again"
    for key, v in got.items():
        m = measured[key]
        if ref[key] is None or v is None:     # undefined at smoke level (e.g. no emptying time of a wet bed)
            assert (ref[key] is None and v is None) or m["undefined_in_one_run"] > 0, (key, ref[key], v)
            continue
        # a measured tolerance of 0 (every resume gave the same number) still allows round-off
        assert abs(v - ref[key]) <= m["tolerance"] + 1e-9 * max(1.0, abs(ref[key])), \
            f"{r['case']} {key}: resumed {v:.6g}, uninterrupted {ref[key]:.6g}, tolerance {m['tolerance']:.3g}"


def test_liquid_bridges_of_a_resumed_wet_run_are_formed_again(killed_and_resumed):
    r = killed_and_resumed
    if r["case"] != "capillary_pea":
        pytest.skip("dry row")
    for x in r["resumed"].attrs["resumes"]:
        assert x["bridges_reformed"] > 100 and x["bridges_not_reformed"] == 0
    lb = cr._array(r["resumed"].time_series["liquid_bridges"])
    assert np.all(lb >= 0)                 # the bridge count is not off by the bridges of the file


def test_reloaded_wet_scene_goes_on_bit_for_bit_with_its_bridges_formed_again():
    # a facet and three grains: nothing else of YADE's reload (collider, contact order) acts
    # there, so the reloaded scene must continue exactly as the one that went on, stretched
    # bridges included; without the reform the radius of every loaded bridge is garbage
    script = os.path.join(REPO, "tests", "yade_capillary_reload.py")
    res = subprocess.run([cr.LAUNCHER, "-n", "-x", script], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [json.loads(ln[7:]) for ln in res.stdout.splitlines() if ln.startswith("RESULT ")]
    assert len(rows) == 5 and sum(r["stretched"] for r in rows) >= 4   # stretched bridges were saved
    for r in rows:
        assert r["not_reformed"] == 0 and r["reformed"] == r["stretched"] + r["touching"], r
        assert r["same_bodies"] and r["same_counter"], r


def test_checkpoints_are_deleted_with_a_complete_run_and_a_rerun_skips(killed_and_resumed):
    r = killed_and_resumed
    scenario = cr.CASES[r["case"]]["scenario"]
    assert not os.path.exists(os.path.join(str(r["out"]), scenario, "checkpoints"))
    again = cr.run_row(r["case"], r["out"], period_s=TEST_PERIOD_S[r["case"]])
    assert again.returncode == 0 and "complete run file exists, skipped" in again.stderr


# ---- checkpoints change nothing; damaged ones; another run's; bad values -------------------
CASE = "linear_vibrating"   # the cheapest row


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plain")
    res = cr.run_row(CASE, out)
    assert res.returncode == 0, res.stderr[-2000:]
    return cr.record(out, CASE)


def test_writing_checkpoints_changes_no_bit_of_the_run(tmp_path, plain_run):
    res = cr.run_row(CASE, tmp_path, period_s=0.2)
    assert res.returncode == 0, res.stderr[-2000:]
    rec = cr.record(tmp_path, CASE)
    assert rec.attrs["checkpoints"]["written"] >= 5 and rec.attrs["resumes"] == []
    assert not cr.differences(plain_run, rec)


def test_a_run_shorter_than_the_period_writes_nothing(tmp_path):
    res = cr.run_row(CASE, tmp_path, period_s=600)
    assert res.returncode == 0, res.stderr[-2000:]
    st = cr.record(tmp_path, CASE).attrs["checkpoints"]
    assert st["written"] == 0 and st["phase_ends_held"] >= 3


def test_damaged_newest_checkpoint_falls_back_to_the_previous_one(tmp_path):
    cr.kill_after(CASE, tmp_path, period_s=0.3, n=2, phase="discharge")
    inside = cr.checkpoints(tmp_path, CASE)
    newest, previous = inside[-1], inside[-2]
    scene = os.path.join(newest, ckpt.SCENE_FILE)
    data = open(scene, "rb").read()
    open(scene, "wb").write(data[: len(data) // 3])
    res = cr.run_row(CASE, tmp_path, period_s=0.3)
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"checkpoint {newest} refused: {ckpt.SCENE_FILE} has" in res.stderr
    assert cr.record(tmp_path, CASE).attrs["resumes"][0]["checkpoint"] == os.path.basename(previous)


def test_all_checkpoints_damaged_restarts_from_zero_bitwise(tmp_path, plain_run):
    cr.kill_after(CASE, tmp_path, period_s=0.5, n=2)
    for p in cr.checkpoints(tmp_path, CASE) + cr.checkpoints(tmp_path, CASE, kind="end"):
        open(os.path.join(p, ckpt.STATE_FILE), "ab").write(b"garbage")
    res = cr.run_row(CASE, tmp_path, period_s=0)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "no usable checkpoint: the run starts from zero" in res.stderr
    rec = cr.record(tmp_path, CASE)
    assert rec.attrs["resumes"] == [] and not cr.differences(plain_run, rec)


def _state_id(case):
    c = cr.CASES[case]
    return params_for_level(c["scenario"], "smoke", dict(s.split("=", 1) for s in c["sets"])).state_id


def _forge(out, case, **meta_changes):
    """A whole-looking checkpoint in the case's checkpoint folder, its meta changed."""
    sid = _state_id(case)
    sc = cr.CASES[case]["scenario"]
    s = ckpt.Store(ckpt.checkpoint_folder(str(out), sc, sid), sc, sid, save_scene=lambda p: open(p, "wb").write(b"x"))
    entry, _ = s.write(ckpt.INSIDE, 0, "pour_0", ckpt.capture({}), dict(phase_names=["pour_0"]))
    mpath = os.path.join(entry.path, ckpt.META_FILE)
    meta = json.load(open(mpath))
    meta.update(meta_changes)
    json.dump(meta, open(mpath, "w"))
    return entry.path, open(mpath).read()


@pytest.mark.parametrize("change, words", [(dict(state_id="ffffffffffffffff"), "state_id 'ffffffffffffffff'"),
                                           (dict(schema_version=99), "schema version 99")])
def test_checkpoint_of_another_run_or_schema_stops_the_run_and_changes_nothing(tmp_path, change, words):
    path, meta_text = _forge(tmp_path, CASE, **change)
    res = cr.run_row(CASE, tmp_path, period_s=0.5, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and path in errors[0] and words in errors[0], errors
    assert open(os.path.join(path, ckpt.META_FILE)).read() == meta_text
    assert not os.path.exists(os.path.join(str(tmp_path), cr.CASES[CASE]["scenario"], "runs",
                                           f"{_state_id(CASE)}.h5"))


@pytest.mark.parametrize("how, name", [("cli", "--checkpoint-s"), ("env", "SILO_CHECKPOINT_S")])
def test_a_bad_checkpoint_period_is_one_error_line(tmp_path, how, name):
    env = dict(os.environ, SILO_CHECKPOINT_S="-5" if how == "env" else "600")
    extra = ["--checkpoint-s", "ten"] if how == "cli" else []
    res = subprocess.run(cr.command(CASE, tmp_path, extra), env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {name}:"), res.stderr[-1000:]


# ---- threads per job ---------------------------------------------------------------------------
def test_driver_refuses_threads_below_one(tmp_path):
    res = subprocess.run([sys.executable, "-m", "yade_scripts.driver", "--level", "smoke", "--only", "vibrating_silo",
                          "--out", str(tmp_path), "--threads", "0"], cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 2 and "--threads: must be >= 1, got 0" in res.stderr
    assert not os.path.exists(os.path.join(str(tmp_path), "vibrating_silo"))


def test_each_job_runs_with_its_threads_and_the_run_file_records_them(tmp_path):
    from yade_scripts import driver
    job = driver.plan_jobs(["vibrating_silo"], "smoke", str(tmp_path), force=False)[0]
    assert driver.job_command(job)[1:3] == ["--threads", "1"]
    job.threads = 2
    cmd = driver.job_command(job)
    assert cmd[1:3] == ["--threads", "2"]
    env = dict(os.environ, YADE_BATCH=f"{job.table}:{job.line}", SILO_CHECKPOINT_S="0")
    res = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    from analysis import io
    assert io.read_run(job.path).attrs["n_threads"] == 2
