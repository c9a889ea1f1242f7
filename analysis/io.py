"""The one HDF5 schema of every run, and atomic writers for run files and summaries.

Layout of a run file (``SCHEMA_VERSION`` = 1)::

    /                      attrs: schema_version, scenario, state_id, params_json,
                                  settings_json, versions_json, completed (bool),
                                  json_attrs (names of the attributes stored as JSON:
                                  dicts, lists and None, decoded on reading),
                                  cpu_time_s, wall_time_s, particle_steps,
                                  n_steps, timestep_s, plus scenario extras
    /time_series/time      simulated time [s] (the axis of every series)
    /time_series/<name>    (n_samples, ...) arrays; attrs units, long_name
    /fields/<name>         anything not on the time axis (final positions, ids,
                           arch grains, snapshots); attrs units, long_name

Every dataset carries ``units`` and ``long_name``.  Files are written to a
temporary name in the same folder and renamed when complete, so a file with the
final name is always whole; ``completed`` is set only by that final write.
"""
from __future__ import annotations

import contextlib
import glob
import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any, Mapping

import h5py
import numpy as np

SCHEMA_VERSION = 1

# ---- the results layout (written here once) -------------------------------------------
#
#   OUT/<scenario>/runs/<state_id>.h5         run files (this module's schema)
#   OUT/<scenario>/logs/<state_id>.log        each run's YADE log
#   OUT/<scenario>/checkpoints/<state_id>/    checkpoints of an unfinished run (deleted when it completes)
#   OUT/<scenario>/vtk/<state_id>/            ParaView snapshots (./run_all.sh --vtk)
#   OUT/<scenario>/summary.json               the scenario's analysis
#   OUT/<scenario>/figures/                   its figures (CSV + PNG)
#   OUT/<scenario>/<study>_study.json         a study's summary
#   OUT/<scenario>/speed_error.json           the speed-against-error summary
#   OUT/sweep/<scenario>/runs/<state_id>.h5   the sweep's run files (a results root of its own)
#   OUT/REPORT.md, OUT/REPORT.html            the report

SWEEP_FOLDER = "sweep"


def repo_root() -> str:
    """The checkout this package runs from."""
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scenario_dir(out_root: str, scenario: str) -> str:
    return os.path.join(out_root, scenario)


def run_dir(out_root: str, scenario: str) -> str:
    return os.path.join(out_root, scenario, "runs")


def run_path(out_root: str, scenario: str, state_id: str) -> str:
    return os.path.join(run_dir(out_root, scenario), f"{state_id}.h5")


def log_path(out_root: str, scenario: str, state_id: str) -> str:
    return os.path.join(out_root, scenario, "logs", f"{state_id}.log")


def summary_path(out_root: str, scenario: str) -> str:
    return os.path.join(out_root, scenario, "summary.json")


def figure_dir(out_root: str, scenario: str) -> str:
    return os.path.join(out_root, scenario, "figures")


def study_path(out_root: str, scenario: str, study: str) -> str:
    return os.path.join(out_root, scenario, f"{study}_study.json")


def speed_error_path(out_root: str, scenario: str) -> str:
    return os.path.join(out_root, scenario, "speed_error.json")


def sweep_dir(out_root: str) -> str:
    """Results root of the speed-against-error sweeps (its runs: ``run_dir(sweep_dir(OUT), s)``)."""
    return os.path.join(out_root, SWEEP_FOLDER)


def stored_dir(kind: str) -> str:
    """Folder of the measured summaries kept in the repository: ``docs/<kind>``
    (``studies``, ``speed_error``)."""
    return os.path.join(repo_root(), "docs", kind)


def run_files(out_root: str, scenario: str) -> list:
    """Paths of every file with a run-file name of ``scenario`` (complete or not), sorted."""
    return sorted(glob.glob(os.path.join(run_dir(out_root, scenario), "*.h5")))


def completed_runs(out_root: str, scenario: str) -> list:
    """Every completed run of ``scenario`` under ``out_root`` (sorted by file name);
    files that are incomplete, truncated, of another scenario or schema are left out."""
    runs = []
    for path in run_files(out_root, scenario):
        try:
            runs.append(read_run(path, scenario=scenario))
        except RunFileError:
            continue
    return runs


class RunFileError(ValueError):
    """A run file is missing, truncated, incomplete, of another scenario or schema."""


@dataclass
class Series:
    """One named array with its units and long name."""

    data: np.ndarray
    units: str
    long_name: str


@dataclass
class RunRecord:
    """Everything a run file holds, in memory."""

    scenario: str
    state_id: str
    params: dict
    settings: dict
    time_series: dict = field(default_factory=dict)   # name -> Series (incl. "time")
    fields: dict = field(default_factory=dict)        # name -> Series
    attrs: dict = field(default_factory=dict)         # scalar extras (cpu_time_s, ...)
    versions: dict = field(default_factory=dict)
    completed: bool = False
    path: str | None = None

    def series(self, name: str) -> np.ndarray:
        try:
            return self.time_series[name].data
        except KeyError:
            raise KeyError(f"{self.path or 'run'}: no time series {name!r}; "
                           f"have {sorted(self.time_series)}") from None

    @property
    def time(self) -> np.ndarray:
        return self.series("time")


def _check_series(where: str, name: str, s: Series):
    if not isinstance(s, Series):
        raise TypeError(f"{where}/{name}: expected a Series, got {type(s).__name__}")
    if not s.units or not s.long_name:
        raise ValueError(f"{where}/{name}: units and long_name are required")


def atomic_path(final_path: str) -> str:
    """A fresh temporary file name in the folder of ``final_path``."""
    folder = os.path.dirname(os.path.abspath(final_path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(final_path) + ".",
                               suffix=".part", dir=folder)
    os.close(fd)
    return tmp


@contextlib.contextmanager
def atomic_write(final_path: str):
    """Yield a temporary path beside ``final_path``; rename it to ``final_path`` when
    the block ends normally, delete it when the block raises (nothing half-written)."""
    tmp = atomic_path(final_path)
    try:
        yield tmp
        # mkstemp makes the file private (0600): give it the mode a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        if os.path.exists(tmp):
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, final_path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_run(path: str, record: RunRecord) -> str:
    """Write ``record`` to ``path`` atomically (temporary name, then rename).

    ``completed`` is stored as given; the caller marks a run complete only when it
    ended normally.  Returns ``path``.
    """
    if "time" not in record.time_series:
        raise ValueError("time_series: a 'time' axis is required")
    n = len(record.time_series["time"].data)
    for name, s in record.time_series.items():
        _check_series("time_series", name, s)
        if len(np.asarray(s.data)) != n:
            raise ValueError(f"time_series/{name}: length {len(s.data)} differs from time axis {n}")
    for name, s in record.fields.items():
        _check_series("fields", name, s)
    with atomic_write(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["scenario"] = record.scenario
        f.attrs["state_id"] = record.state_id
        f.attrs["params_json"] = json.dumps(record.params, sort_keys=True)
        f.attrs["settings_json"] = json.dumps(record.settings, sort_keys=True)
        f.attrs["versions_json"] = json.dumps(record.versions, sort_keys=True)
        json_attrs = []
        for k, v in record.attrs.items():
            if isinstance(v, (dict, list, tuple)) or v is None:
                f.attrs[k] = json.dumps(v)
                json_attrs.append(k)
            else:
                f.attrs[k] = v
        f.attrs["json_attrs"] = json.dumps(json_attrs)
        for gname, group in (("time_series", record.time_series), ("fields", record.fields)):
            g = f.create_group(gname)
            for name, s in group.items():
                d = g.create_dataset(name, data=np.asarray(s.data))
                d.attrs["units"] = s.units
                d.attrs["long_name"] = s.long_name
        f.attrs["completed"] = bool(record.completed)
    return path


def _attr(v):
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, np.generic):
        v = v.item()
    return v


_RESERVED = {"schema_version", "scenario", "state_id", "params_json", "settings_json",
             "versions_json", "completed", "json_attrs"}


def read_run(path: str, *, scenario: str | None = None, allow_incomplete: bool = False) -> RunRecord:
    """Read a run file; refuse incomplete, truncated, other-scenario or other-schema files.

    Raises
    ------
    RunFileError
        with the file name and what is wrong.
    """
    if not os.path.exists(path):
        raise RunFileError(f"{path}: no such run file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise RunFileError(f"{path}: not a readable HDF5 file (truncated or corrupt?): {e}") from None
    with f:
        a = f.attrs
        if "schema_version" not in a:
            raise RunFileError(f"{path}: not a silo run file (no schema_version attribute)")
        ver = int(_attr(a["schema_version"]))
        if ver != SCHEMA_VERSION:
            raise RunFileError(f"{path}: schema version {ver}, this package reads {SCHEMA_VERSION}")
        scen = _attr(a["scenario"])
        if scenario is not None and scen != scenario:
            raise RunFileError(f"{path}: file of scenario {scen!r}, expected {scenario!r}")
        completed = bool(_attr(a.get("completed", False)))
        if not completed and not allow_incomplete:
            raise RunFileError(f"{path}: run is not marked completed (interrupted or failed); "
                               "pass allow_incomplete=True to read it anyway")
        rec = RunRecord(scenario=scen, state_id=_attr(a["state_id"]),
                        params=json.loads(_attr(a["params_json"])),
                        settings=json.loads(_attr(a["settings_json"])),
                        versions=json.loads(_attr(a["versions_json"])),
                        completed=completed, path=path)
        json_attrs = set(json.loads(_attr(a["json_attrs"]))) if "json_attrs" in a else set()
        for k in a:
            if k not in _RESERVED:
                v = _attr(a[k])
                rec.attrs[k] = json.loads(v) if k in json_attrs else v
        for gname, target in (("time_series", rec.time_series), ("fields", rec.fields)):
            if gname not in f:
                raise RunFileError(f"{path}: group /{gname} missing")
            for name, d in f[gname].items():
                target[name] = Series(d[()], _attr(d.attrs.get("units", "")),
                                      _attr(d.attrs.get("long_name", "")))
    return rec


def is_complete(path: str, scenario: str | None = None) -> bool:
    """True when ``path`` is a readable, completed run file (of ``scenario``)."""
    try:
        read_run(path, scenario=scenario)
    except RunFileError:
        return False
    return True


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf -> None (JSON has no NaN), numpy scalars and arrays ->
    Python numbers and lists, tuples -> lists."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json(path: str, obj: Any) -> str:
    """Write JSON atomically (temporary name, then rename); NaN is refused."""
    with atomic_write(path) as tmp, open(tmp, "w") as f:
        json.dump(obj, f, indent=2, sort_keys=True, allow_nan=False)
        f.write("\n")
    return path


def write_csv(path: str, columns: Mapping[str, np.ndarray], header_units: Mapping[str, str] | None = None) -> str:
    """Write equal-length columns as CSV atomically; header ``name [unit]``."""
    names = list(columns)
    arrays = [np.asarray(columns[n], float) for n in names]
    n = {len(a) for a in arrays}
    if len(n) > 1:
        raise ValueError(f"write_csv: columns of different lengths {sorted(n)}")
    units = header_units or {}
    header = ",".join(f"{k} [{units[k]}]" if k in units else k for k in names)
    with atomic_write(path) as tmp:
        np.savetxt(tmp, np.column_stack(arrays) if arrays else np.zeros((0, 0)),
                   delimiter=",", header=header, comments="", fmt="%.10g")
    return path


def read_csv(path: str) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv`; keys are the names without units."""
    with open(path) as f:
        lines = f.readlines()
    names = [h.split(" [")[0] for h in lines[0].strip().split(",")]
    rows = [line for line in lines[1:] if line.strip()]
    if not rows:    # a table of no rows (e.g. a figure of a study whose runs all arched at once)
        return {n: np.empty(0) for n in names}
    data = np.loadtxt(rows, delimiter=",", ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def read_summary_json(path: str, scenario: str, required_keys, *, scenario_key_required: bool = False):
    """A scenario's JSON summary (summary.json, speed_error.json), checked; None when
    the file does not exist.  Raises ValueError naming the file when it is unreadable
    or truncated, not an object, of another scenario (its ``scenario`` key; a missing
    key is accepted unless ``scenario_key_required``) or lacks one of ``required_keys``."""
    import json
    if not os.path.exists(path):
        return None
    try:
        with open(path) as f:
            s = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: unreadable or truncated JSON ({e})") from None
    if not isinstance(s, dict):
        raise ValueError(f"{path}: expected a JSON object")
    found = s.get("scenario", None if scenario_key_required else scenario)
    if found != scenario:
        raise ValueError(f"{path}: summary of scenario {found!r}, expected {scenario!r}")
    for key in required_keys:
        if key not in s:
            raise ValueError(f"{path}: missing key {key!r} (incomplete summary)")
    return s
