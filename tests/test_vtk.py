"""ParaView snapshots (``./run_all.sh --vtk``, ``$SILO_VTK_PERIOD_S``): real smoke runs of
three scenes with snapshots on — soybean clumps, the vibrating silo at 20 Hz (moving
panels), the wet pea silo (liquid bridges) — checked against the run files written by
the same runs (grain counts, positions, phase ends, the panels' imposed motion), and the
bad-input paths of the driver and of a scene."""
import glob
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from analysis import io
from silolib.params import params_for_level
from yade_scripts.common import vtk

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
GRAIN_ARRAYS = {"radii", "linVelVec", "linVelLen", "angVelVec", "id", "clumpId", "materialId", "grainId"}
WET_ARRAYS = {"liquidBridges", "stretchedBridges"}
WALL_ARRAYS = {"materialId", "id", "force"}
VIB_SETS = ("frequency_Hz=20", "amplitude_m=0.0015")   # the 20 Hz row of vibrating_silo.smoke.table
PEA_WET_SETS = ("cohesion_over_cmax=0.25", "seed=1")    # the wet row of pea_silo.smoke.table


def run_scene(scenario, out, sets=(), period=None, timeout=900):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("YADE_BATCH", None)
    env.pop(vtk.ENV_PERIOD, None)
    if period is not None:
        env[vtk.ENV_PERIOD] = str(period)
    cmd = ["nice", "-n", "10", LAUNCHER, "-n", "-x", os.path.join(REPO, "yade_scripts", f"{scenario}.py"),
           "--level", "smoke", "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO, env=env)


def finished_run(scenario, out, sets, period):
    res = run_scene(scenario, out, sets, period)
    assert res.returncode == 0, res.stderr[-3000:]
    files = glob.glob(str(out / scenario / "runs" / "*.h5"))
    assert len(files) == 1
    return io.read_run(files[0], scenario=scenario)


@pytest.fixture(scope="module")
def soybean(tmp_path_factory):
    out = tmp_path_factory.mktemp("vtk_soybean")
    return out, finished_run("soybean_silo", out, (), 0.1), 0.1


@pytest.fixture(scope="module")
def vibrating(tmp_path_factory):
    out = tmp_path_factory.mktemp("vtk_vibrating")
    # a stale snapshot of an earlier run of the same row and a file of the user's in its folder
    folder = vtk.snapshot_dir(str(out), "vibrating_silo", params_for_level("vibrating_silo", "smoke", dict(
        s.split("=") for s in VIB_SETS)).state_id)
    os.makedirs(folder)
    with open(os.path.join(folder, "grains_00999.vtu"), "w") as f:
        f.write("stale")
    with open(os.path.join(folder, "my_notes.txt"), "w") as f:
        f.write("kept")
    # 0.03 s: not a multiple of the 0.05 s vibration period, so the snapshots sample its phases
    return out, finished_run("vibrating_silo", out, VIB_SETS, 0.03), 0.03


@pytest.fixture(scope="module")
def pea_wet(tmp_path_factory):
    out = tmp_path_factory.mktemp("vtk_pea")
    return out, finished_run("pea_silo", out, PEA_WET_SETS, 0.1), 0.1


def series_of(out, rec):
    """(collection entries, index rows, folder) of a run, with the checks every series passes."""
    a = rec.attrs
    folder = os.path.join(str(out), a["vtk_dir"])
    assert os.path.normpath(a["vtk_dir"]) == os.path.join(rec.scenario, "vtk", rec.state_id)
    pvd = os.path.join(str(out), a["vtk_collection"])
    ET.parse(pvd)                                                  # the collection is XML
    entries = vtk.read_collection(pvd)
    index = vtk.read_index(os.path.join(str(out), a["vtk_index"]))
    times = sorted({e["time_s"] for e in entries})
    assert a["vtk_snapshot_count"] == len(times) == len(index) > 2
    for part, name in ((0, "grains"), (1, "walls")):
        mine = [e for e in entries if e["part"] == part]
        assert [e["name"] for e in mine] == [name] * len(times)
        t = [e["time_s"] for e in mine]
        assert t == times and all(b > a for a, b in zip(t, t[1:]))  # time order, one per time
        for e in mine:
            root = ET.parse(os.path.join(folder, e["file"])).getroot()   # every file is XML
            assert root.tag == "VTKFile" and root.get("type") == "UnstructuredGrid"
    assert [r["time_s"] for r in index] == times
    return entries, index, folder


def grains_at(folder, row):
    return vtk.read_vtu(os.path.join(folder, row["grains_file"]))


def check_phases_and_period(rec, index, period):
    """A snapshot at every phase end (its time and label), one at least every period."""
    by_time = {r["time_s"]: r for r in index}
    for ph in rec.attrs["phases"]:
        row = by_time.get(ph["t_end_s"])
        assert row is not None, f"no snapshot at the end of {ph['name']} (t = {ph['t_end_s']})"
        assert f"end of {ph['name']}" in row["label"].split("; ")
    t = [r["time_s"] for r in index]
    assert t[0] < 0.2 * period
    # one hook period (50 steps) late at most: far below a missed snapshot's gap of 2 periods
    assert max(np.diff(t)) <= 1.2 * period
    assert index[-1]["time_s"] == rec.attrs["phases"][-1]["t_end_s"]


def test_soybean_clumps_snapshots(soybean):
    out, rec, period = soybean
    entries, index, folder = series_of(out, rec)
    check_phases_and_period(rec, index, period)
    last = grains_at(folder, index[-1])
    pd = last["point_data"]
    assert GRAIN_ARRAYS <= set(pd) and not (WET_ARRAYS & set(pd))
    # the grains left at the end are the run file's: four member spheres per clump, clump ids
    in_scene = rec.attrs["grain_balance"]["in_scene"]
    assert in_scene > 0
    assert last["n_points"] == 4 * in_scene == index[-1]["n_spheres"]
    grain, counts = np.unique(pd["grainId"], return_counts=True)
    assert len(grain) == in_scene == index[-1]["n_grains"] and set(counts) == {4}
    assert np.array_equal(pd["clumpId"].astype(int), pd["grainId"]) and pd["clumpId"].min() >= 0
    assert np.allclose(pd["radii"], rec.attrs["member_radius_m"])
    # the clump centres of the run file's end state are the centroids of the members' points
    # (symmetric template; YADE's discretized centre of mass is off by < 1 % of a member
    # radius), one clump each: distinct clumps are a member diameter apart or more
    order = np.argsort(pd["grainId"], kind="stable")
    centroids = last["points"][order].reshape(-1, 4, 3).mean(axis=1)
    final = np.asarray(rec.fields["final_positions"].data)
    assert len(final) == in_scene
    dist = np.linalg.norm(centroids[:, None, :] - final[None, :, :], axis=2)
    nearest = dist.argmin(axis=1)
    assert len(set(nearest.tolist())) == in_scene
    assert dist.min(axis=1).max() < 0.05 * rec.attrs["member_radius_m"]
    walls = vtk.read_vtu(os.path.join(folder, index[-1]["walls_file"]))
    assert WALL_ARRAYS <= set(walls["cell_data"]) and walls["n_cells"] == index[-1]["n_facets"] > 0


def test_vibrating_panels_move_as_imposed(vibrating):
    out, rec, period = vibrating
    entries, index, folder = series_of(out, rec)
    check_phases_and_period(rec, index, period)
    names = set(os.listdir(folder))
    assert "grains_00999.vtu" not in names and "my_notes.txt" in names   # stale removed, user file kept
    A, f = rec.params["amplitude_m"], rec.params["frequency_Hz"]
    t_vib = rec.attrs["vibration_start_s"]
    assert t_vib > index[0]["time_s"]

    def walls(row):
        w = vtk.read_vtu(os.path.join(folder, row["walls_file"]))
        assert WALL_ARRAYS <= set(w["cell_data"])
        return dict(zip(w["cell_data"]["id"].tolist(), w["points"].reshape(-1, 3, 3)))

    rest = walls(index[0])
    seen = []
    for row in index:
        w = walls(row)
        disp = max(float(np.abs(w[i] - rest[i]).max()) for i in w)
        # u = A sin(2π f (t − t_vib)) along each wall normal (Newton lags one step: ≪ 3 % of A)
        expected = A * abs(math.sin(2 * math.pi * f * (row["time_s"] - t_vib))) if row["time_s"] > t_vib else 0.0
        assert abs(disp - expected) <= 0.03 * A, (row["time_s"], disp, expected)
        seen.append(disp)
    assert max(seen) > 0.9 * A
    # the orifice lid is gone from the walls after the opening
    t_open = rec.attrs["outlet_open_time_s"]
    assert index[-1]["n_facets"] < index[0]["n_facets"] and index[-1]["time_s"] > t_open
    last = grains_at(folder, index[-1])
    in_scene = rec.attrs["grain_balance"]["in_scene"]
    assert last["n_points"] == in_scene and np.array_equal(last["point_data"]["grainId"],
                                                           last["point_data"]["id"].astype(int))
    assert np.all(last["point_data"]["clumpId"] == -1)


def test_snapshots_change_no_physics(vibrating, tmp_path):
    """The same row without snapshots: the same state_id and bitwise the same run file data."""
    out, rec, _ = vibrating
    plain = finished_run("vibrating_silo", tmp_path, VIB_SETS, None)
    assert plain.state_id == rec.state_id
    assert "vtk_dir" not in plain.attrs and not os.path.exists(tmp_path / "vibrating_silo" / "vtk")
    # NaN marks an empty profile bin in both runs: equal there too
    for name in rec.time_series:
        assert np.array_equal(plain.series(name), rec.series(name), equal_nan=True), name
    for name in rec.fields:
        assert np.array_equal(plain.fields[name].data, rec.fields[name].data, equal_nan=True), name


def test_wet_pea_snapshots_count_bridges(pea_wet):
    out, rec, period = pea_wet
    entries, index, folder = series_of(out, rec)
    check_phases_and_period(rec, index, period)
    by_label = {lab: r for r in index for lab in r["label"].split("; ")}
    # the bed when the outlet opened: every grain of the run file's initial state
    bed = grains_at(folder, by_label["end of relax"])
    pd = bed["point_data"]
    assert GRAIN_ARRAYS | WET_ARRAYS <= set(pd)
    assert bed["n_points"] == rec.attrs["n_grains_bed"]
    order = np.argsort(pd["id"])
    assert np.allclose(bed["points"][order], rec.fields["initial_positions"].data, atol=1e-6)
    assert np.allclose(pd["radii"][order], rec.fields["initial_radii"].data, rtol=1e-12)
    # bridges: formed at contacts, so in a settled wet bed about the coordination number
    # (3-7 for a random packing) and a few stretched ones; stretched ones are bridges too
    lb, sb = pd["liquidBridges"], pd["stretchedBridges"]
    assert np.all(sb >= 0) and np.all(lb >= sb)
    assert 2.0 <= lb.mean() <= 12.0 and sb.sum() > 0
    assert lb.max() <= 16   # more than a kissing number of 12 neighbours (+ walls) is impossible
    # the first snapshot, of the loose lattice before any contact, has no bridge
    first = grains_at(folder, index[0])["point_data"]
    assert first["liquidBridges"].sum() == 0
    # the end: the grains left in the silo (z > 0) are the run file's, where it says
    last = grains_at(folder, index[-1])
    above = last["points"][:, 2] > 0
    ids = last["point_data"]["id"][above].astype(int)
    assert sorted(ids.tolist()) == sorted(np.asarray(rec.fields["final_ids"].data).tolist())
    assert last["n_points"] == rec.attrs["grain_balance"]["in_scene"]


def test_files_read_by_vtk_itself(pea_wet):
    """VTK's own XML reader (what ParaView uses) reads every file with the arrays and
    values the package's reader sees."""
    try:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    except ImportError:
        pytest.skip("VTK's Python module is missing: apt-get install python3-vtk9")
    out, rec, _ = pea_wet
    entries, index, folder = series_of(out, rec)
    for e in entries:
        path = os.path.join(folder, e["file"])
        r = vtkXMLUnstructuredGridReader()
        r.SetFileName(path)
        r.Update()
        grid, mine = r.GetOutput(), vtk.read_vtu(path)
        assert grid.GetNumberOfPoints() == mine["n_points"] and grid.GetNumberOfCells() == mine["n_cells"]
        for data, key in ((grid.GetPointData(), "point_data"), (grid.GetCellData(), "cell_data")):
            got = {data.GetArrayName(i): vtk_to_numpy(data.GetArray(i)) for i in range(data.GetNumberOfArrays())}
            assert set(got) == set(mine[key])
            for name, arr in got.items():
                assert np.array_equal(arr, mine[key][name]), (e["file"], name)


# ---- bad input -----------------------------------------------------------------------------
def driver(args, timeout=120):
    env = dict(os.environ)
    env.pop(vtk.ENV_PERIOD, None)
    return subprocess.run([sys.executable, "-m", "yade_scripts.driver"] + args, cwd=REPO, capture_output=True,
                          text=True, timeout=timeout, env=env)


def error_lines(stderr):
    return [line for line in stderr.splitlines() if "error:" in line]


@pytest.mark.parametrize("args, option", [
    (["--vtk", "--vtk-period-s", "0"], "--vtk-period-s"),
    (["--vtk", "--vtk-period-s", "-0.5"], "--vtk-period-s"),
    (["--vtk", "--vtk-period-s", "nan"], "--vtk-period-s"),
    (["--vtk", "--vtk-period-s", "often"], "--vtk-period-s"),
    (["--vtk-period-s", "0.1"], "--vtk-period-s"),     # without --vtk
    (["--vtk", "--redraw"], "--vtk"),                  # --redraw runs nothing
])
def test_driver_refuses_bad_vtk_options(tmp_path, args, option):
    out = tmp_path / "never"
    res = driver(args + ["--level", "smoke", "--only", "vibrating_silo", "--out", str(out)])
    assert res.returncode == 2, res.stderr
    errors = error_lines(res.stderr)
    assert len(errors) == 1 and option in errors[0], res.stderr
    assert not out.exists()


def test_driver_dry_run_accepts_vtk_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    res = driver(["--vtk", "--dry-run", "--level", "smoke", "--out", str(out)])
    assert res.returncode == 0, res.stderr
    assert "run(s) to start" in res.stdout and not out.exists()


def test_driver_refuses_unwritable_vtk_folder_before_any_run(tmp_path):
    out = tmp_path / "out"
    (out / "pea_silo").mkdir(parents=True)
    (out / "pea_silo" / "vtk").write_text("a file where the snapshot folder goes")
    res = driver(["--vtk", "--level", "smoke", "--only", "pea_silo", "--out", str(out)])
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr
    errors = error_lines(res.stderr)
    assert len(errors) == 1 and "--vtk" in errors[0] and "is a file" in errors[0], res.stderr
    assert sorted(os.listdir(out)) == ["pea_silo"] and os.listdir(out / "pea_silo") == ["vtk"]


@pytest.mark.parametrize("value", ["0", "-1", "soon"])
def test_scene_refuses_bad_period_in_its_environment(tmp_path, value):
    res = run_scene("vibrating_silo", tmp_path, VIB_SETS, value, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    errors = error_lines(res.stderr)
    assert len(errors) == 1 and vtk.ENV_PERIOD in errors[0], res.stderr[-2000:]
    assert not glob.glob(str(tmp_path / "vibrating_silo" / "runs" / "*"))
    assert not (tmp_path / "vibrating_silo" / "vtk").exists()


def test_scene_refuses_unwritable_vtk_folder(tmp_path):
    (tmp_path / "vibrating_silo").mkdir()
    (tmp_path / "vibrating_silo" / "vtk").write_text("not a folder")
    res = run_scene("vibrating_silo", tmp_path, VIB_SETS, 0.1, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    errors = error_lines(res.stderr)
    assert len(errors) == 1 and "--vtk" in errors[0] and "is a file" in errors[0], res.stderr[-2000:]
    assert not glob.glob(str(tmp_path / "vibrating_silo" / "runs" / "*"))


def test_period_and_folder_checks_without_yade(tmp_path):
    assert vtk.parse_period("0.25", "--x") == 0.25
    for bad in ("0", "-3", "inf", "nan", "", None, "1s"):
        with pytest.raises(ValueError, match="--x"):
            vtk.parse_period(bad, "--x")
    vtk.check_folder_creatable(str(tmp_path / "a" / "b"))
    assert not (tmp_path / "a").exists()                # checked, not created
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        vtk.check_folder_creatable(str(tmp_path / "f" / "b"))
    assert vtk.from_environment(str(tmp_path), "s", "id", environ={}) is None
    with pytest.raises(ValueError, match=vtk.ENV_PERIOD):
        vtk.from_environment(str(tmp_path), "s", "id", environ={vtk.ENV_PERIOD: "-1"})


def test_collection_lists_files_in_time_order(tmp_path):
    entries = [dict(time_s=t, grains_file=f"grains_{k:05d}.vtu", walls_file=f"walls_{k:05d}.vtu")
               for k, t in enumerate([0.3, 0.1, 0.2])]
    path = str(tmp_path / "x.pvd")
    vtk.write_collection(path, entries)
    got = vtk.read_collection(path)
    assert [(e["time_s"], e["part"], e["file"]) for e in got] == [
        (0.1, 0, "grains_00001.vtu"), (0.1, 1, "walls_00001.vtu"), (0.2, 0, "grains_00002.vtu"),
        (0.2, 1, "walls_00002.vtu"), (0.3, 0, "grains_00000.vtu"), (0.3, 1, "walls_00000.vtu")]
    assert not [n for n in os.listdir(tmp_path) if n != "x.pvd"]   # no temporary left


def test_reader_reads_every_encoding_vtk_writes(tmp_path):
    """read_vtu against VTK's own writer: appended and inline base64, zlib or none."""
    try:
        from vtkmodules.vtkCommonCore import vtkDoubleArray, vtkIntArray, vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter
    except ImportError:
        pytest.skip("VTK's Python module is missing: apt-get install python3-vtk9")
    rng = np.random.default_rng(3)
    pts, vel, ids = rng.normal(size=(1000, 3)), rng.normal(size=(1000, 3)), rng.integers(-5, 10**6, 1000)
    grid, points = vtkUnstructuredGrid(), vtkPoints()
    for p in pts:
        points.InsertNextPoint(*p)
    grid.SetPoints(points)
    v, i = vtkDoubleArray(), vtkIntArray()
    v.SetName("velocity")
    v.SetNumberOfComponents(3)
    i.SetName("ids")
    for row, k in zip(vel, ids):
        v.InsertNextTuple3(*row)
        i.InsertNextValue(int(k))
    grid.GetPointData().AddArray(v)
    grid.GetPointData().AddArray(i)
    for mode in ("appended", "binary", "ascii"):
        for compressed in (False, True):
            path = str(tmp_path / f"{mode}_{compressed}.vtu")
            w = vtkXMLUnstructuredGridWriter()
            w.SetFileName(path)
            w.SetInputData(grid)
            if not compressed:
                w.SetCompressorTypeToNone()
            getattr(w, {"appended": "SetDataModeToAppended", "binary": "SetDataModeToBinary",
                        "ascii": "SetDataModeToAscii"}[mode])()
            w.EncodeAppendedDataOn()
            w.Write()
            got = vtk.read_vtu(path)
            assert got["n_points"] == 1000
            assert np.allclose(got["points"], pts, rtol=1e-6, atol=1e-6)   # VTK stores points as float32
            tol = 1e-15 if mode != "ascii" else 1e-5                        # ascii: VTK prints ~6 digits
            assert np.allclose(got["point_data"]["velocity"], vel, rtol=tol, atol=tol)
            assert np.array_equal(got["point_data"]["ids"], ids)
