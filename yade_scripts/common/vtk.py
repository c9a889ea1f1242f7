"""ParaView snapshots of a run: grains and walls as VTK XML files plus one ``.pvd``
collection per run, written at every phase end and every ``period_s`` of simulated time.

A run setting, not physics: it is switched on by the environment variable
``SILO_VTK_PERIOD_S`` (``./run_all.sh --vtk [--vtk-period-s S]`` sets it for its jobs),
is not a parameter, so it does not change the ``state_id``, and it only reads the scene.

Layout, under the results folder ``OUT``::

    OUT/<scenario>/vtk/<state_id>/<state_id>.pvd   the time series: open this in ParaView
                                  grains_00000.vtu  grains (one point per sphere)
                                  walls_00000.vtu   walls (one triangle per facet)
                                  snapshots.csv     index: time, step, why, files, counts, cost

The files are written by YADE's own exporter, ``VTKRecorder`` (C++, VTK's XML writer,
zlib-compressed base64: valid XML).  YADE's other exporter, ``yade.export.VTKExporter``,
writes legacy ``.vtk`` files, which a ``.pvd`` collection cannot list (ParaView's
collection reader only has readers for the XML formats), so it is not used.  A few
arrays the recorder does not know are added to its files here (inline ASCII arrays):

grains (point data): ``radii`` [m], ``linVelVec`` [m/s], ``linVelLen`` [m/s],
``angVelVec`` [rad/s], ``angVelLen`` [rad/s], ``id`` (sphere body id), ``clumpId``
(the clump's body id for a clump member, -1 for a single sphere), ``materialId``
(YADE material index), ``grainId`` (the grain: the clump id of a member, else the
sphere's id — the ids of ``Outflow`` and the run file); wet runs (a capillary law in the
engine list) add ``liquidBridges`` (bridges of the grain that exist: formed at a contact,
not yet ruptured — wet contacts and stretched bridges, to grains and walls) and
``stretchedBridges`` (those of them between separated surfaces, where the capillary force
acts: the bridges YADE's ``NLiqBridg`` counts).

walls (cell data): ``materialId``, ``id`` (facet body id), ``force`` [N] (contact force
on the facet in the step of the snapshot).  Facets are written at their current position,
so moving panels move in the series.

Every file is written under a temporary name in its folder and renamed when complete;
the collection and the index are rewritten (atomically) after every snapshot, so a run
that stops early (a blow-up) leaves a series that opens, ending at the failed phase.
This module imports YADE only inside :class:`Snapshots` (the driver and the tests import
the rest with plain Python).
"""
from __future__ import annotations

import base64
import csv
import io
import math
import os
import re
import tempfile
import time
import xml.etree.ElementTree as ET
import zlib

import numpy as np

ENV_PERIOD = "SILO_VTK_PERIOD_S"
DEFAULT_PERIOD_S = 0.1   # [s] of simulated time between two periodic snapshots (10 per simulated second)
FOLDER = "vtk"
INDEX_NAME = "snapshots.csv"
GRAIN_FILE = "grains_{:05d}.vtu"
WALL_FILE = "walls_{:05d}.vtu"
# YADE VTKRecorder recorders: spheres with velocities, ids, clump ids, materials; facets
RECORDERS = ["spheres", "velocity", "id", "clumpId", "materialId", "facets"]
INDEX_COLUMNS = ("index", "time_s", "iteration", "label", "grains_file", "walls_file", "n_spheres",
                 "n_grains", "n_facets", "cpu_s", "bytes")
_OWN_FILE = re.compile(r"^((grains|walls)_\d{5}\.vtu|snapshots\.csv|\.vtk-part-.*)$")


class VtkError(ValueError):
    """Snapshots cannot be written (bad period, unwritable folder, unexpected file)."""


def snapshot_dir(out_root: str, scenario: str, state_id: str) -> str:
    """``OUT/<scenario>/vtk/<state_id>``: the snapshots of one run."""
    return os.path.join(out_root, scenario, FOLDER, state_id)


def collection_path(folder: str, state_id: str) -> str:
    return os.path.join(folder, f"{state_id}.pvd")


def parse_period(text, option: str) -> float:
    """Simulated time between two snapshots [s] from ``text``; VtkError naming
    ``option`` unless a finite number > 0."""
    try:
        period = float(text)
    except (TypeError, ValueError):
        raise VtkError(f"{option}: expected a simulated time in seconds, got {text!r}") from None
    if not (math.isfinite(period) and period > 0):
        raise VtkError(f"{option}: the snapshot period must be a finite time > 0 s, got {text!r}")
    return period


def check_folder_creatable(path: str, option: str = "--vtk"):
    """Refuse (VtkError naming ``option``) a folder that cannot be created or written,
    without creating anything: every existing part of ``path`` must be a folder, the
    deepest existing one writable."""
    path = os.path.abspath(path)
    probe = path
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise VtkError(f"{option}: cannot write snapshots to {path}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise VtkError(f"{option}: cannot write snapshots to {path}: {probe} is not writable")


# ---- collection (.pvd) and index ---------------------------------------------------------
def write_collection(path: str, entries):
    """The ``.pvd`` of ``entries`` (dicts with ``time_s``, ``grains_file``, ``walls_file``),
    in time order: part 0 the grains, part 1 the walls of each time.  Atomic."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for e in sorted(entries, key=lambda e: e["time_s"]):
        t = repr(float(e["time_s"]))
        for part, (name, key) in enumerate((("grains", "grains_file"), ("walls", "walls_file"))):
            if e.get(key):
                ET.SubElement(coll, "DataSet", timestep=t, group="", part=str(part), name=name, file=e[key])
    ET.indent(root)
    _atomic_text(path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")


def read_collection(path: str) -> list:
    """The data sets of a ``.pvd``: ``[{time_s, part, name, file}, ...]`` in file order."""
    root = ET.parse(path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise ValueError(f"{path}: not a VTK collection (.pvd)")
    return [dict(time_s=float(d.get("timestep")), part=int(d.get("part", "0")), name=d.get("name", ""),
                 file=d.get("file")) for d in root.iter("DataSet")]


def _write_index(path: str, entries):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(INDEX_COLUMNS)
    for e in entries:
        w.writerow([repr(e[c]) if isinstance(e[c], float) else e[c] for c in INDEX_COLUMNS])
    _atomic_text(path, buf.getvalue())


def read_index(path: str) -> list:
    """``snapshots.csv`` as a list of dicts (numbers converted)."""
    with open(path, newline="") as f:
        out = []
        for row in csv.DictReader(f):
            for k in ("index", "iteration", "n_spheres", "n_grains", "n_facets", "bytes"):
                row[k] = int(row[k])
            for k in ("time_s", "cpu_s"):
                row[k] = float(row[k])
            out.append(row)
        return out


def _atomic_text(path: str, text: str):
    fd, tmp = tempfile.mkstemp(prefix=".vtk-part-", dir=os.path.dirname(path))
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())   # as readable as the .vtu files VTK writes (mkstemp: owner only)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ---- VTK XML reading (tests and users without ParaView) ------------------------------------
_DTYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "i1", "UInt8": "u1", "Int16": "<i2", "UInt16": "<u2",
           "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8"}


def read_vtu(path: str, names=None) -> dict:
    """A VTK XML UnstructuredGrid file as numpy arrays: ``n_points``, ``n_cells``,
    ``points`` (n, 3), ``point_data`` and ``cell_data`` ({name: array}, vectors (n, 3);
    only the arrays in ``names`` when given, then no points).  Reads what VTK's writer
    makes here: ``ascii``, ``binary`` and ``appended`` base64 arrays, zlib-compressed or
    not (raw appended data is refused)."""
    root = ET.parse(path).getroot()
    header = root.get("header_type", "UInt32")
    hdt = np.dtype(_DTYPES[header])
    compressed = root.get("compressor") == "vtkZLibDataCompressor"
    appended = root.find("AppendedData")
    stream = ""
    if appended is not None:
        if appended.get("encoding") != "base64":
            raise ValueError(f"{path}: raw appended data is not supported")
        stream = (appended.text or "").strip()
        if not stream.startswith("_"):
            raise ValueError(f"{path}: appended data does not start with '_'")
        stream = stream[1:]

    def decode(arr):
        dt = np.dtype(_DTYPES[arr.get("type")])
        fmt = arr.get("format")
        if fmt == "ascii":
            return np.array((arr.text or "").split(), dtype=float).astype(dt)
        text = (arr.text or "").strip() if fmt == "binary" else stream[int(arr.get("offset")):]
        return _decode_base64(text, dt, hdt, compressed)

    piece = root.find("UnstructuredGrid/Piece")
    out = dict(n_points=int(piece.get("NumberOfPoints")), n_cells=int(piece.get("NumberOfCells")),
               point_data={}, cell_data={})
    for section, key, n in (("PointData", "point_data", out["n_points"]), ("CellData", "cell_data", out["n_cells"])):
        for arr in piece.find(section).findall("DataArray"):
            if names is not None and arr.get("Name") not in names:
                continue
            a = decode(arr)
            ncomp = int(arr.get("NumberOfComponents", "1"))
            out[key][arr.get("Name")] = a[:n * ncomp].reshape(n, ncomp) if ncomp > 1 else a[:n]
    if names is None:
        out["points"] = decode(piece.find("Points/DataArray"))[:3 * out["n_points"]].reshape(-1, 3)
    return out


def _decode_base64(text: str, dt, hdt, compressed: bool) -> np.ndarray:
    """One base64 array of VTK's writer.  Compressed: a header [number of blocks, block
    size, last block size, compressed size of each block] encoded on its own, then the
    zlib blocks; uncompressed: [byte count] and the bytes in one encoding."""
    w = hdt.itemsize
    if not compressed:
        n_head = 4 * math.ceil(w / 3)
        nbytes = int(np.frombuffer(base64.b64decode(text[:n_head])[:w], hdt)[0])
        raw = base64.b64decode(text[:4 * math.ceil((w + nbytes) / 3)])[w:w + nbytes]
        return np.frombuffer(raw, dt)
    first = base64.b64decode(text[:4 * math.ceil(3 * w / 3)])
    nblocks = int(np.frombuffer(first[:w], hdt)[0])
    head_len = 4 * math.ceil((3 + nblocks) * w / 3)
    head = np.frombuffer(base64.b64decode(text[:head_len])[:(3 + nblocks) * w], hdt)
    sizes = [int(s) for s in head[3:]]
    data = base64.b64decode(text[head_len:head_len + 4 * math.ceil(sum(sizes) / 3)])
    chunks, pos = [], 0
    for s in sizes:
        chunks.append(zlib.decompress(data[pos:pos + s]))
        pos += s
    return np.frombuffer(b"".join(chunks), dt)


def _data_array(name: str, values, vtk_type: str) -> str:
    """An inline ASCII <DataArray> (vectors: rows of 3)."""
    a = np.asarray(values)
    ncomp = a.shape[1] if a.ndim == 2 else 1
    flat = a.ravel()
    body = " ".join(f"{v:d}" for v in flat) if vtk_type.startswith(("Int", "UInt")) else \
        " ".join(f"{v:.9g}" for v in flat)
    comp = f' NumberOfComponents="{ncomp}"' if ncomp > 1 else ""
    return f'        <DataArray type="{vtk_type}" Name="{name}"{comp} format="ascii">\n          {body}\n        </DataArray>\n'


def _add_arrays(path: str, section: str, arrays: list, expected_count: int, count_attr: str):
    """Insert inline arrays before ``</section>`` of the file the recorder wrote, after
    checking that it holds ``expected_count`` points or cells (the order of the arrays)."""
    with open(path) as f:
        text = f.read()
    m = re.search(count_attr + r'="\s*(\d+)\s*"', text)
    if m is None or int(m.group(1)) != expected_count:
        raise VtkError(f"--vtk: {path}: the recorder wrote {m.group(1) if m else '?'} {count_attr}, "
                       f"expected {expected_count}")
    if not arrays:
        return
    close = f"</{section}>"
    at = text.find(close)
    if at < 0:
        empty = f"<{section}/>"
        at = text.find(empty)
        if at < 0:
            raise VtkError(f"--vtk: {path}: no <{section}> section")
        text = text[:at] + f"<{section}>\n" + "".join(arrays) + "      " + close + text[at + len(empty):]
    else:
        text = text[:at] + "".join(arrays).lstrip() + "      " + text[at:]
    with open(path, "w") as f:
        f.write(text)


# ---- the run's snapshots ----------------------------------------------------------------------
class Snapshots:
    """Snapshots of the running scene into ``folder`` (see the module docstring).

    ``periodic()`` is called by the run loop every tick: a snapshot at the first tick at
    or after each multiple of ``period_s`` of simulated time (tick = the run loop's hook
    period of steps, so a snapshot comes at most one hook period late); ``phase_end(name)``
    at every phase end.  Two calls in the same step give one snapshot with both labels.
    Earlier snapshot files of the same run (same state_id, e.g. a rerun with --force)
    are removed when the run starts."""

    def __init__(self, folder: str, scenario: str, state_id: str, period_s: float):
        import yade
        from yade.wrapper import VTKRecorder
        self.folder = os.path.abspath(folder)
        self.scenario, self.state_id = scenario, state_id
        self.period_s = parse_period(period_s, ENV_PERIOD)
        check_folder_creatable(self.folder)
        try:
            os.makedirs(self.folder, exist_ok=True)
            for name in os.listdir(self.folder):
                if _OWN_FILE.match(name) or name == f"{state_id}.pvd":
                    os.unlink(os.path.join(self.folder, name))
        except OSError as e:
            raise VtkError(f"--vtk: cannot write snapshots to {self.folder}: {e.strerror}") from None
        self._O = yade.wrapper.Omega()
        self._recorder = VTKRecorder(recorders=list(RECORDERS), label="vtk_snapshots")
        self.collection = collection_path(self.folder, state_id)
        self.index = os.path.join(self.folder, INDEX_NAME)
        self.entries = []
        self._next_time = 0.0
        self._capillary = None

    # -- when -----------------------------------------------------------------------------
    def periodic(self):
        O = self._O
        if O.time >= self._next_time - 1e-12:
            self.snapshot("periodic")
            # the next multiple of the period (times comparable between runs)
            self._next_time = self.period_s * (math.floor(O.time / self.period_s + 1e-9) + 1)

    def phase_end(self, name: str, error: BaseException | None = None):
        """Snapshot at the end of phase ``name``; when the phase was stopped by ``error``
        (a blow-up), a failure here is reported on stderr and not raised, so that the run
        stops with the original error."""
        if error is None:
            self.snapshot(f"end of {name}")
            return
        try:
            self.snapshot(f"end of {name} (stopped: {type(error).__name__})")
        except Exception as e:   # keep the run's own error
            import sys
            sys.stderr.write(f"[vtk] WARNING: no snapshot of the failed phase {name}: {e}\n")

    # -- what -----------------------------------------------------------------------------
    def snapshot(self, label: str):
        O = self._O
        if self.entries and self.entries[-1]["iteration"] == O.iter:
            if label not in self.entries[-1]["label"].split("; "):
                self.entries[-1]["label"] += "; " + label
                _write_index(self.index, self.entries)
            return
        cpu0 = time.process_time()
        k = len(self.entries)
        prefix = os.path.join(self.folder, f".vtk-part-{os.getpid()}-{k}-")
        rec = self._recorder
        rec.fileName = prefix
        written = []
        try:
            rec()
            written = [prefix + f"{kind}.{O.iter}.vtu" for kind in ("spheres", "facets")]
            for p in written:
                if not os.path.exists(p):
                    raise VtkError(f"--vtk: YADE's VTKRecorder did not write {p}")
            n_spheres, n_grains, n_facets = self._add_own_arrays(*written)
            names = (GRAIN_FILE.format(k), WALL_FILE.format(k))
            size = 0
            for tmp, name in zip(written, names):
                size += os.path.getsize(tmp)
                os.replace(tmp, os.path.join(self.folder, name))
            written = []
        except OSError as e:
            raise VtkError(f"--vtk: cannot write snapshots to {self.folder}: {e.strerror}") from None
        finally:
            for p in written:
                if os.path.exists(p):
                    os.unlink(p)
        entry = dict(index=k, time_s=float(O.time), iteration=int(O.iter), label=label,
                     grains_file=names[0], walls_file=names[1], n_spheres=n_spheres, n_grains=n_grains,
                     n_facets=n_facets, cpu_s=0.0, bytes=size)
        self.entries.append(entry)
        try:
            write_collection(self.collection, self.entries)
            entry["cpu_s"] = time.process_time() - cpu0
            _write_index(self.index, self.entries)
        except OSError as e:
            raise VtkError(f"--vtk: cannot write snapshots to {self.folder}: {e.strerror}") from None

    def _is_wet(self) -> bool:
        """A capillary (liquid bridge) law in the engine list."""
        if self._capillary is None:
            from yade.wrapper import InteractionLoop, Law2_ScGeom_ViscElCapPhys_Basic
            self._capillary = any(isinstance(f, Law2_ScGeom_ViscElCapPhys_Basic)
                                  for e in self._O.engines if isinstance(e, InteractionLoop)
                                  for f in e.lawDispatcher.functors)
        return self._capillary

    def _add_own_arrays(self, grains_path: str, walls_path: str):
        """Add grainId (and the bridge counts) to the grains file, id and force to the
        walls file; returns (spheres, grains, facets) in the snapshot."""
        from yade.wrapper import Facet, Sphere
        O = self._O
        bodies = O.bodies
        n = len(bodies)
        grain_of = np.full(n, -1, np.int64)
        facet_ids, forces = [], []
        for i in range(n):   # in id order, as the recorder writes them
            b = bodies[i]
            if b is None:
                continue
            if isinstance(b.shape, Sphere):
                grain_of[i] = b.clumpId if b.isClumpMember else i
            elif isinstance(b.shape, Facet):
                facet_ids.append(i)
                f = O.forces.f(i)
                forces.append((f[0], f[1], f[2]))
        # the recorder's own id array gives the order of its points
        sphere_ids = read_vtu_point_array(grains_path, "id").astype(np.int64)
        if len(sphere_ids) and (sphere_ids.min() < 0 or sphere_ids.max() >= n or np.any(grain_of[sphere_ids] < 0)):
            raise VtkError(f"--vtk: {grains_path}: sphere ids that are not spheres of the scene")
        arrays = [_data_array("grainId", grain_of[sphere_ids], "Int64")]
        if self._is_wet():
            from yade.wrapper import ViscElCapPhys
            bridges = np.zeros(n, np.int64)
            stretched = np.zeros(n, np.int64)
            for I in O.interactions:
                if not I.isReal:
                    continue
                ph = I.phys
                if isinstance(ph, ViscElCapPhys) and ph.liqBridgeCreated:
                    bridges[I.id1] += 1
                    bridges[I.id2] += 1
                    if ph.liqBridgeActive:
                        stretched[I.id1] += 1
                        stretched[I.id2] += 1
            arrays += [_data_array("liquidBridges", bridges[sphere_ids], "Int32"),
                       _data_array("stretchedBridges", stretched[sphere_ids], "Int32")]
        _add_arrays(grains_path, "PointData", arrays, len(sphere_ids), "NumberOfPoints")
        _add_arrays(walls_path, "CellData",
                    [_data_array("id", np.array(facet_ids, np.int64), "Int64"),
                     _data_array("force", np.array(forces, float).reshape(-1, 3), "Float64")],
                    len(facet_ids), "NumberOfCells")
        return int(len(sphere_ids)), int(len(np.unique(grain_of[sphere_ids]))), len(facet_ids)

    # -- run file -----------------------------------------------------------------------------
    def attrs(self, out_root: str) -> dict:
        """Run-file attributes: where the snapshots are (relative to the results folder
        ``out_root``), how many, the period and their cost."""
        rel = os.path.relpath(self.folder, out_root)
        return dict(vtk_dir=rel, vtk_collection=os.path.join(rel, os.path.basename(self.collection)),
                    vtk_index=os.path.join(rel, INDEX_NAME), vtk_snapshot_count=len(self.entries),
                    vtk_period_s=self.period_s, vtk_cpu_time_s=float(sum(e["cpu_s"] for e in self.entries)),
                    vtk_bytes=int(sum(e["bytes"] for e in self.entries)))


def read_vtu_point_array(path: str, name: str) -> np.ndarray:
    """One point-data array of a VTK XML file (e.g. the recorder's ``id``)."""
    data = read_vtu(path, names=(name,))["point_data"]
    if name not in data:
        raise VtkError(f"--vtk: {path}: no point data {name!r}")
    return data[name]


def from_environment(out_root: str, scenario: str, state_id: str, environ=None) -> Snapshots | None:
    """The run's :class:`Snapshots` when ``$SILO_VTK_PERIOD_S`` is set (non-empty), else None."""
    environ = os.environ if environ is None else environ
    text = environ.get(ENV_PERIOD, "").strip()
    if not text:
        return None
    period = parse_period(text, f"{ENV_PERIOD} (--vtk-period-s)")
    return Snapshots(snapshot_dir(out_root, scenario, state_id), scenario, state_id, period)
