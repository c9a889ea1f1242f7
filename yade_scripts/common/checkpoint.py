"""Checkpoints of a run and what a resumed run needs from them (docs/CHECKPOINTS.md).

A checkpoint is one folder ``OUT/<scenario>/checkpoints/<state_id>/<seq>-<kind>-p<phase>-<name>/``:

``scene.yade``
    the YADE scene (``O.save``, boost binary archive): bodies with their states, clumps,
    materials, interactions with their history (shear forces, Mindlin displacements,
    liquid-bridge flags), engines with their attributes (PyRunner commands and periods,
    HarmonicMotionEngine phases, the GlobalStiffnessTimeStepper's last step), time,
    step, dt and the energy tracker.
``state.pkl``
    the run's Python state as a tree of plain data (:func:`capture`): recorder buffers,
    the phase and its bookkeeping, stop-rule state, outflow bookkeeping, the blow-up
    guard, the scene's registered state (poured batches, RNG states, snapshots), work
    counts, CPU time so far.
``meta.json``
    what the checkpoint is (schema version, scenario, state_id, settings, phase, step,
    time) and the SHA-256 and size of the two files above; written last.

The folder is written under a temporary name and renamed, so a checkpoint with its final
name is whole unless the disk corrupted it afterwards; :meth:`Store.read` checks the
sizes and hashes and refuses a checkpoint that does not match (:class:`Refused`), and
:meth:`Store.plan_resume` then falls back to the previous one.  A checkpoint of another
state_id, scenario or schema version is not a fallback case but an error
(:class:`CheckpointError`): the run stops and nothing is changed.

``kind`` is ``inside`` (written at the wall-time period during a phase; the newest two
are kept) or ``end`` (written when a phase ends; all are kept until the run is complete,
because a resumed run replays the scene script and needs the state at the end of every
completed phase).

YADE is imported only by the functions that touch the scene (``save_scene``,
``load_scene``, ``after_load``), so the rest is tested without it.
"""
from __future__ import annotations

import hashlib
import io as _io
import json
import math
import os
import pickle
import re
import shutil
import time
import types
from dataclasses import dataclass, field

import numpy as np

#: version of this module's checkpoint layout; a checkpoint of another version is refused
SCHEMA_VERSION = 1
SCENE_FILE = "scene.yade"     # no .xml / .gz suffix: YADE writes its binary archive, uncompressed
STATE_FILE = "state.pkl"
META_FILE = "meta.json"
INSIDE, END = "inside", "end"
KEEP_INSIDE = 2               # newest checkpoints written inside phases that are kept
DEFAULT_PERIOD_S = 600.0      # wall-clock seconds between two checkpoints inside a phase
#: at the default period, the period is at least this many times the last write's wall time
#: (checkpoints cost at most 1/COST_FACTOR = 2 % of the run's wall time, whatever the scene size)
COST_FACTOR = 50.0
_NAME = re.compile(r"^(\d{6})-(inside|end)-p(\d{3})-([A-Za-z0-9_-]+)$")   # no dot: "<name>.refused" is not one
_TMP_PREFIX = ".tmp-"
_REFUSED_SUFFIX = ".refused"


class CheckpointError(ValueError):
    """A checkpoint that must not be resumed and must not be replaced silently: another
    state_id, scenario, schema version or run settings, or a scene script that no longer
    matches it.  The run stops with this message (exit status 2) and changes nothing."""


class Refused(Exception):
    """A checkpoint that is damaged (missing file, truncated, hash mismatch, unreadable
    state): the resume falls back to the previous checkpoint."""


def checkpoint_folder(out_root: str, scenario: str, state_id: str) -> str:
    """Where the checkpoints of one run live: ``OUT/<scenario>/checkpoints/<state_id>/``."""
    return os.path.join(out_root, scenario, "checkpoints", state_id)


def period_from(text, name="--checkpoint-s") -> float:
    """The checkpoint period [s] from a CLI or environment string: a finite number >= 0
    (0 = no checkpoints)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected seconds (a number >= 0, 0 = no checkpoints), got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name}: expected seconds (a number >= 0, 0 = no checkpoints), got {text!r}")
    return v


# ---------------------------------------------------------------------------------------------
# the Python state as a tree of plain data
# ---------------------------------------------------------------------------------------------
_NODE = "\x00ckpt-node"       # first item of a tuple that is a node of the tree (never user data)
_SCALARS = (type(None), bool, int, float, complex, str, bytes)


def _is_skipped(x) -> bool:
    """Wiring, not state: functions and methods (recreated by the replayed script), modules,
    and YADE objects (part of the scene file; a Python reference to one is stale after a
    load, so scenes look engines up by label)."""
    if isinstance(x, (types.FunctionType, types.MethodType, types.BuiltinFunctionType, types.ModuleType,
                      type)):
        return True
    top = (getattr(type(x), "__module__", "") or "").split(".")[0]
    return top in ("yade", "minieigen", "_minieigen", "functools")


def _is_leaf(x) -> bool:
    if isinstance(x, _SCALARS) or isinstance(x, np.generic):
        return True
    if isinstance(x, np.ndarray):
        return x.dtype != object
    if isinstance(x, (tuple, frozenset)):
        return all(_is_leaf(v) for v in x)
    return False


def capture(root):
    """The state reachable from ``root`` as a tree of plain data that pickles without any
    class of ours: scalars, numpy arrays and tuples of them are kept as they are; lists,
    dicts, sets, objects (their attributes) and numpy random generators (their state)
    become nodes, and an object reached twice is stored once and referenced (aliases
    survive the round trip).  Functions, methods, modules and YADE objects are skipped
    (they are wiring); any other type raises TypeError naming where it was found."""
    memo, keep = {}, []
    keep_marker = (_NODE, "keep", -1)

    def node(kind, x, *extra):
        n = len(memo)
        memo[id(x)] = n
        keep.append(x)                 # ids stay unique while the capture runs
        return [_NODE, kind, n, *extra]

    def cap(x, where):
        if _is_leaf(x):
            return x
        if _is_skipped(x):
            return keep_marker         # wiring inside a container: the live one is kept
        if id(x) in memo:
            return (_NODE, "ref", memo[id(x)])
        if isinstance(x, list):
            out = node("list", x)
            out.append([cap(v, f"{where}[{i}]") for i, v in enumerate(x)])
            return tuple(out)
        if isinstance(x, tuple):
            return (_NODE, "tuple", -1, [cap(v, f"{where}[{i}]") for i, v in enumerate(x)])
        if isinstance(x, dict):
            out = node("dict", x)
            items = []
            for k, v in x.items():
                if not _is_leaf(k):
                    raise TypeError(f"checkpoint: {where}: dict key {k!r} is not plain data")
                items.append((k, cap(v, f"{where}[{k!r}]")))
            out.append(items)
            return tuple(out)
        if isinstance(x, set):
            bad = [v for v in x if not _is_leaf(v)]
            if bad:
                raise TypeError(f"checkpoint: {where}: set element {bad[0]!r} is not plain data")
            out = node("set", x)
            out.append(list(x))        # iteration order: the restored set is refilled in this order
            return tuple(out)
        if isinstance(x, np.random.Generator):
            out = node("rng", x)
            out.append(x.bit_generator.state)
            return tuple(out)
        if isinstance(x, np.random.RandomState):
            out = node("randomstate", x)
            out.append(x.get_state())
            return tuple(out)
        if hasattr(x, "__dict__"):
            out = node("obj", x, f"{type(x).__module__}.{type(x).__qualname__}")
            out.append({a: cap(v, f"{where}.{a}") for a, v in vars(x).items() if not _is_skipped(v)})
            return tuple(out)
        raise TypeError(f"checkpoint: {where}: cannot store a {type(x).__module__}.{type(x).__qualname__} "
                        f"(give plain data, lists, dicts, sets, numpy arrays or objects of them)")

    return cap(root, "state")


def restore(live, tree, where="state"):
    """Make ``live`` equal to the captured ``tree`` and return it, in place wherever the
    live object is of the captured kind, so that every reference the scene script holds
    (a closure's dict, the list the guard shares with the scene) sees the restored
    values.  Sets are cleared and refilled in their saved iteration order (the same
    order whether the process was resumed or only reloaded).  An object is never
    created: a captured object needs a live object of the same class (else
    CheckpointError: the scene script no longer matches the checkpoint)."""
    memo = {}

    def res(live, v, where):
        if not (isinstance(v, tuple) and len(v) >= 3 and v[0] == _NODE):
            return v
        kind, n = v[1], v[2]
        if kind == "keep":
            return live
        if kind == "ref":
            return memo[n]
        if kind == "tuple":
            old = live if isinstance(live, tuple) and len(live) == len(v[3]) else (None,) * len(v[3])
            return tuple(res(old[i], it, f"{where}[{i}]") for i, it in enumerate(v[3]))
        if kind == "list":
            target = live if isinstance(live, list) else []
            memo[n] = target
            old = list(target)
            target[:] = [res(old[i] if i < len(old) else None, it, f"{where}[{i}]") for i, it in enumerate(v[3])]
            return target
        if kind == "dict":
            target = live if isinstance(live, dict) else {}
            memo[n] = target
            old = dict(target)
            target.clear()
            for k, it in v[3]:
                target[k] = res(old.get(k), it, f"{where}[{k!r}]")
            return target
        if kind == "set":
            target = live if isinstance(live, set) else set()
            memo[n] = target
            target.clear()
            for x in v[3]:
                target.add(x)
            return target
        if kind == "rng":
            if not isinstance(live, np.random.Generator):
                raise CheckpointError(f"{where}: the scene has {type(live).__name__} where the checkpoint "
                                      f"has a numpy Generator (scene script changed since the checkpoint?)")
            live.bit_generator.state = v[3]
            memo[n] = live
            return live
        if kind == "randomstate":
            if not isinstance(live, np.random.RandomState):
                raise CheckpointError(f"{where}: the scene has {type(live).__name__} where the checkpoint "
                                      f"has a numpy RandomState (scene script changed since the checkpoint?)")
            live.set_state(v[3])
            memo[n] = live
            return live
        if kind == "obj":
            cls, attrs = v[3], v[4]
            have = f"{type(live).__module__}.{type(live).__qualname__}"
            if live is None or have.split(".")[-1] != cls.split(".")[-1]:
                raise CheckpointError(f"{where}: the scene has {have if live is not None else 'nothing'} where "
                                      f"the checkpoint has a {cls} (scene script changed since the checkpoint?)")
            memo[n] = live
            for a, it in attrs.items():
                setattr(live, a, res(getattr(live, a, None), it, f"{where}.{a}"))
            return live
        raise CheckpointError(f"{where}: unknown node kind {kind!r} in the checkpoint")

    return res(live, tree, where)


class _PlainUnpickler(pickle.Unpickler):
    """Unpickles plain data and numpy arrays only: a damaged or foreign state file cannot
    make the unpickler import or call anything else."""

    _ALLOWED = {("numpy.core.multiarray", "_reconstruct"), ("numpy", "ndarray"), ("numpy", "dtype"),
                ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "_reconstruct"),
                ("numpy._core.multiarray", "scalar"), ("builtins", "set"), ("builtins", "frozenset"),
                ("builtins", "complex"), ("numpy.core.numeric", "_frombuffer"),
                ("numpy._core.numeric", "_frombuffer")}

    def find_class(self, module, name):
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not plain data")


def root_keys(tree, name: str) -> list:
    """Keys of the dict stored under ``name`` in a captured root dict (e.g. the names of the
    scene state a checkpoint holds)."""
    if not (isinstance(tree, tuple) and tree[:2] == (_NODE, "dict")):
        raise Refused("the state is not a captured dict")
    for k, v in tree[3]:
        if k == name:
            if isinstance(v, tuple) and v[:2] == (_NODE, "dict"):
                return [kk for kk, _ in v[3]]
            return []
    return []


def dumps(tree) -> bytes:
    return pickle.dumps(tree, protocol=5)


def loads(blob: bytes):
    return _PlainUnpickler(_io.BytesIO(blob)).load()


# ---------------------------------------------------------------------------------------------
# the folder of one run's checkpoints
# ---------------------------------------------------------------------------------------------
@dataclass
class Entry:
    """One checkpoint folder: its sequence number, kind and phase (from its name)."""

    path: str
    seq: int
    kind: str
    phase_index: int
    phase_name: str

    @property
    def name(self) -> str:
        return os.path.basename(self.path)


@dataclass
class Plan:
    """What a resumed run does: the checkpoint ``point`` it continues from (its meta and
    state), and for every completed phase the ``end`` checkpoint whose state the replayed
    script gets when it reaches that phase."""

    point: Entry
    meta: dict
    state: object
    ends: dict = field(default_factory=dict)   # phase index -> (Entry, meta, state)
    consumed: bool = False


def _sha256(path, chunk=1 << 22) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                return h.hexdigest()
            h.update(b)


def _fsync_file(path):
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", name) or "phase"


class Store:
    """The checkpoints of one run (``folder``), written, checked, chosen and deleted here.

    ``save_scene(path)`` writes the YADE scene (default :func:`save_scene`; the tests give
    a stand-in)."""

    def __init__(self, folder: str, scenario: str, state_id: str, save_scene=None):
        self.folder = folder
        self.scenario = scenario
        self.state_id = state_id
        self._save_scene = save_scene

    # ---- listing -------------------------------------------------------------------------
    def entries(self) -> list:
        """Every checkpoint with a final name, oldest first."""
        try:
            names = os.listdir(self.folder)
        except FileNotFoundError:
            return []
        out = []
        for n in names:
            m = _NAME.match(n)
            if m and os.path.isdir(os.path.join(self.folder, n)):
                out.append(Entry(os.path.join(self.folder, n), int(m.group(1)), m.group(2), int(m.group(3)),
                                 m.group(4)))
        return sorted(out, key=lambda e: e.seq)

    def leftovers(self) -> list:
        """Folders of checkpoints whose writing was interrupted, and refused ones."""
        try:
            names = os.listdir(self.folder)
        except FileNotFoundError:
            return []
        return sorted(os.path.join(self.folder, n) for n in names
                      if n.startswith(_TMP_PREFIX) or n.endswith(_REFUSED_SUFFIX))

    # ---- writing -------------------------------------------------------------------------
    def write(self, kind: str, phase_index: int, phase_name: str, state, meta: dict, scene_bytes=None) -> tuple:
        """Write one checkpoint (temporary folder, renamed when whole); returns
        ``(entry, bytes written)``.  ``state``: a captured tree, or its pickle (bytes);
        ``scene_bytes``: the scene as :func:`scene_bytes` gave it earlier (a phase end held
        in memory), else the current scene is saved.  ``meta`` is stored beside the
        identity and hashes."""
        if kind not in (INSIDE, END):
            raise ValueError(f"kind: {kind!r}")
        os.makedirs(self.folder, exist_ok=True)
        existing = self.entries()
        seq = (existing[-1].seq + 1) if existing else 1
        name = f"{seq:06d}-{kind}-p{phase_index:03d}-{_safe_name(phase_name)}"
        final = os.path.join(self.folder, name)
        tmp = os.path.join(self.folder, f"{_TMP_PREFIX}{name}-{os.getpid()}")
        os.makedirs(tmp)
        t0, c0 = time.time(), time.process_time()
        try:
            scene = os.path.join(tmp, SCENE_FILE)
            if scene_bytes is None:
                (self._save_scene or save_scene)(scene)
                _fsync_file(scene)
            else:
                with open(scene, "wb") as f:
                    f.write(scene_bytes)
                    f.flush()
                    os.fsync(f.fileno())
            with open(os.path.join(tmp, STATE_FILE), "wb") as f:
                f.write(state if isinstance(state, bytes) else dumps(state))
                f.flush()
                os.fsync(f.fileno())
            files = {fn: dict(size=os.path.getsize(os.path.join(tmp, fn)), sha256=_sha256(os.path.join(tmp, fn)))
                     for fn in (SCENE_FILE, STATE_FILE)}
            full = dict(meta, schema_version=SCHEMA_VERSION, scenario=self.scenario, state_id=self.state_id,
                        seq=seq, kind=kind, phase_index=int(phase_index), phase_name=phase_name, files=files,
                        written_at=time.strftime("%Y-%m-%dT%H:%M:%S"),
                        write_wall_s=time.time() - t0, write_cpu_s=time.process_time() - c0)
            with open(os.path.join(tmp, META_FILE), "w") as f:
                json.dump(full, f, indent=1, sort_keys=True)
                f.flush()
                os.fsync(f.fileno())
            _fsync_dir(tmp)
            os.rename(tmp, final)
            _fsync_dir(self.folder)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        size = sum(v["size"] for v in files.values())
        return Entry(final, seq, kind, int(phase_index), _safe_name(phase_name)), size

    def prune(self, keep_inside: int = KEEP_INSIDE) -> list:
        """Delete the checkpoints written inside phases except the newest ``keep_inside``
        (the phase-end checkpoints are all kept: a resume replays every completed phase)."""
        inside = [e for e in self.entries() if e.kind == INSIDE]
        gone = inside[:-keep_inside] if keep_inside > 0 else inside
        for e in gone:
            shutil.rmtree(e.path, ignore_errors=True)
        return gone

    def delete_all(self):
        """Remove every checkpoint of the run, interrupted writes and refused ones, then the
        (empty) folder and the (empty) ``checkpoints`` folder above it."""
        for e in self.entries():
            shutil.rmtree(e.path, ignore_errors=True)
        for p in self.leftovers():
            shutil.rmtree(p, ignore_errors=True)
        for d in (self.folder, os.path.dirname(self.folder)):
            try:
                os.rmdir(d)
            except OSError:
                break

    def set_aside(self, entries) -> list:
        """Rename ``entries`` (refused, or newer than the resume point: an abandoned
        continuation) to ``<name>.refused``: they are no longer candidates, and are
        deleted with the others when the run is complete.  Returns the new paths."""
        out = []
        for e in entries:
            dst = e.path + _REFUSED_SUFFIX
            k = 1
            while os.path.exists(dst):
                dst = f"{e.path}{_REFUSED_SUFFIX}.{k}"
                k += 1
            os.rename(e.path, dst)
            out.append(dst)
        return out

    # ---- reading -------------------------------------------------------------------------
    def read(self, entry: Entry) -> tuple:
        """``(meta, state tree)`` of a checkpoint after checking it: Refused when a file is
        missing, truncated, corrupted or unreadable; CheckpointError when it is whole but
        belongs to another schema version, scenario or state_id."""
        mpath = os.path.join(entry.path, META_FILE)
        try:
            with open(mpath) as f:
                meta = json.load(f)
        except FileNotFoundError:
            raise Refused(f"{META_FILE} missing (interrupted write?)") from None
        except (OSError, ValueError) as e:
            raise Refused(f"{META_FILE} unreadable ({e})") from None
        if not isinstance(meta, dict) or "schema_version" not in meta or "files" not in meta:
            raise Refused(f"{META_FILE} is not a checkpoint description")
        if meta["schema_version"] != SCHEMA_VERSION:
            raise CheckpointError(f"checkpoint {entry.path}: schema version {meta['schema_version']!r}, this "
                                  f"package reads version {SCHEMA_VERSION}; move the folder away or rerun with "
                                  f"--force (starts from zero)")
        if meta.get("scenario") != self.scenario or meta.get("state_id") != self.state_id:
            raise CheckpointError(f"checkpoint {entry.path}: written for {meta.get('scenario')!r} state_id "
                                  f"{meta.get('state_id')!r}, this run is {self.scenario!r} state_id "
                                  f"{self.state_id!r} (copied from another run?); move it away or rerun with "
                                  f"--force (starts from zero)")
        if (meta.get("seq"), meta.get("kind"), meta.get("phase_index")) != (entry.seq, entry.kind,
                                                                            entry.phase_index):
            raise Refused(f"{META_FILE} describes checkpoint {meta.get('seq')}-{meta.get('kind')}-"
                          f"p{meta.get('phase_index')}, not this folder")
        for fn in (SCENE_FILE, STATE_FILE):
            want = meta["files"].get(fn)
            p = os.path.join(entry.path, fn)
            if not want:
                raise Refused(f"{META_FILE} lists no {fn}")
            if not os.path.exists(p):
                raise Refused(f"{fn} missing")
            size = os.path.getsize(p)
            if size != want.get("size"):
                raise Refused(f"{fn} has {size} bytes, {want.get('size')} were written (truncated?)")
            if _sha256(p) != want.get("sha256"):
                raise Refused(f"{fn}: SHA-256 differs from the one written (corrupted)")
        try:
            with open(os.path.join(entry.path, STATE_FILE), "rb") as f:
                state = loads(f.read())
        except Exception as e:   # any failure of a damaged file is a refusal, never a crash
            raise Refused(f"{STATE_FILE} unreadable ({type(e).__name__}: {e})") from None
        return meta, state

    def plan_resume(self, check_meta=None) -> tuple:
        """``(Plan or None, messages)``: the newest checkpoint that is whole and whose
        completed phases all have a whole phase-end checkpoint written before it, with
        those phase-end checkpoints.  Each damaged candidate adds a message naming it and
        the next older one is tried; None means start from zero.  ``check_meta(meta)``
        may raise CheckpointError (e.g. other run settings).  Candidates newer than the
        chosen one (damaged) are set aside."""
        entries = self.entries()
        messages = []
        for cand in reversed(entries):
            try:
                meta, state = self.read(cand)
                if check_meta is not None:
                    check_meta(meta)
                names = meta.get("phase_names")
                last_done = cand.phase_index - 1 if cand.kind == INSIDE else cand.phase_index
                if not isinstance(names, list) or len(names) != cand.phase_index + 1:
                    raise Refused(f"{META_FILE}: phase list {names!r} does not end at phase {cand.phase_index}")
                ends = {}
                for j in range(last_done + 1):
                    if cand.kind == END and j == cand.phase_index:
                        ends[j] = (cand, meta, state)
                        continue
                    older = [e for e in entries if e.kind == END and e.phase_index == j and e.seq < cand.seq]
                    if not older:
                        raise Refused(f"the end checkpoint of completed phase {j} ({names[j]}) is missing")
                    e = older[-1]
                    try:
                        m, s = self.read(e)
                    except Refused as r:
                        raise Refused(f"needs {e.path}, refused: {r}") from None
                    if m.get("phase_names") != names[:j + 1]:
                        raise Refused(f"phase-end checkpoint {e.path} belongs to another phase sequence "
                                      f"({m.get('phase_names')} vs {names[:j + 1]})")
                    ends[j] = (e, m, s)
                newer = [e for e in entries if e.seq > cand.seq]
                if newer:
                    moved = self.set_aside(newer)
                    messages.append("set aside (newer than the resume point, not usable): "
                                    + ", ".join(moved))
                return Plan(cand, meta, state, ends), messages
            except Refused as r:
                messages.append(f"checkpoint {cand.path} refused: {r}; trying the previous one")
        if entries:
            messages.append("no usable checkpoint: the run starts from zero")
            self.set_aside(entries)
        return None, messages


# ---------------------------------------------------------------------------------------------
# the YADE scene
# ---------------------------------------------------------------------------------------------
def save_scene(path: str):
    """``O.save`` of the current scene (the run is paused between two steps)."""
    import yade
    yade.wrapper.Omega().save(path)


def scene_bytes() -> bytes:
    """The current scene as ``O.save`` would write it (binary archive), in memory."""
    import yade
    return yade.wrapper.Omega().sceneToString()


def load_scene(path: str):
    """``O.load`` of a checkpoint's scene (replaces the current scene)."""
    import yade
    yade.wrapper.Omega().load(path)


def engine_timings() -> list:
    """Per engine of the current list: class, label, execTime [ns], execCount.  YADE's
    timing counters are not saved by ``O.save``; the run file's ``engine_time_s`` would
    otherwise count only the steps after the last resume."""
    import yade
    return [(type(e).__name__, e.label, int(e.execTime), int(e.execCount)) for e in yade.wrapper.Omega().engines]


def restore_engine_timings(saved: list):
    import yade
    engines = yade.wrapper.Omega().engines
    if len(engines) != len(saved):
        return
    for e, (cls, label, t, n) in zip(engines, saved):
        if type(e).__name__ == cls and e.label == label:
            e.execTime, e.execCount = t, n


def _closest_point_on_triangle(p, a, b, c):
    """The point of triangle abc nearest to p (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return a
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return a + ab * (d1 / (d1 - d3))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    denom = 1.0 / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom)


def _touching_position(mover, anchor):
    """Where the sphere ``mover`` touches ``anchor`` (a sphere or a facet) along the line
    to its nearest point, overlapping by a millionth of its radius."""
    from yade.wrapper import Facet
    p = np.array(mover.state.pos)
    r = mover.shape.radius
    if isinstance(anchor.shape, Facet):
        ori = anchor.state.ori
        verts = [np.array(anchor.state.pos + ori * v) for v in anchor.shape.vertices]
        q = _closest_point_on_triangle(p, *verts)
        reach = r
    else:
        q = np.array(anchor.state.pos)
        reach = r + anchor.shape.radius
    d = p - q
    dist = float(np.sqrt(d @ d))
    return tuple(q + d * (reach * (1.0 - 1e-6) / dist))


_VISCEL_FIELDS = ("shearForce", "normalForce", "Fn", "Fv")
#: geometry and physics objects given back to interactions from Python.  boost.python hands a
#: Python-held object to C++ with a deleter that releases the Python wrapper; YADE's
#: simulation thread drops interactions without Python's lock, which aborts the interpreter
#: if that release frees the wrapper (measured).  Kept here for the life of the process, the
#: wrappers are never freed from that thread (a few hundred bytes per interaction of a resumed
#: wet scene).
_GIVEN_BACK = []
_BRIDGE_FIELDS = ("sCrit", "liqBridgeCreated", "liqBridgeActive")


def _phys_fields(ph):
    """The fields of a ViscEl(Cap)Phys that the interaction loop changes."""
    names = _VISCEL_FIELDS + (_BRIDGE_FIELDS if hasattr(ph, "liqBridgeCreated") else ())
    return tuple((n, tuple(v) if hasattr(v, "__len__") else v) for n, v in ((n, getattr(ph, n)) for n in names))


def reform_liquid_bridges(interaction_loop) -> dict:
    """Give every liquid bridge of a loaded scene its effective radius back (YADE 2023.02a).

    ``ViscElCapPhys::R``, the effective radius of a bridge, is a plain C++ member, not a
    registered attribute: ``O.save`` does not write it and ``O.load`` leaves it
    uninitialised (whatever the heap held).  ``Law2_ScGeom_ViscElCapPhys_Basic`` sets R
    only when a bridge forms (``liqBridgeCreated`` false and the grains touching) and
    derives the rupture distance ``sCrit`` and the Willett-type force from it at every
    step, so every loaded bridge would act with a garbage radius (a large R: a large
    attraction, grains pulled through a facet; R = 0: a NaN rupture distance).  R is not
    reachable from Python.

    So the law itself forms each bridge again on the loaded interaction object: the
    scene's interaction loop is called once (no step) with ``liqBridgeCreated`` false and
    the grain moved to touch its partner; R comes out of the law's own formula with the
    true radii.  Bodies not in the round are put in another subdomain, so the loop resets
    their interactions untouched (``requestErase``) instead of computing them; every
    interaction is then given back its geometry and physics objects, ``iterMadeReal``, the
    fields the loop changed (``normal``, ``contactPoint``, ``shearForce``,
    ``normalForce``, ``Fn``, ``Fv``, the bridge flags) and the grains their positions, bit
    for bit; a contact the moved grain made with a third body is undone.  A round moves
    each grain once and never moves a partner of the round.

    ``liqBridgeActive`` is left false on every bridge: it only gates the law's bridge
    counters, which are not saved either and restart at 0 (:func:`bridge_counter_offsets`
    says what to add).  Returns ``bridges_reformed``, ``bridges_not_reformed`` (dropped:
    they rupture at the next step; expected 0), and the loaded state the counters need:
    ``active_at_load`` (bridges flagged active), ``active_volume_at_load`` [m^3], and the
    law (``law``)."""
    import yade
    from yade import Vector3
    from yade.wrapper import Law2_ScGeom_ViscElCapPhys_Basic, Sphere, ViscElCapPhys, ViscElPhys
    laws = [f for f in interaction_loop.lawDispatcher.functors if isinstance(f, Law2_ScGeom_ViscElCapPhys_Basic)]
    if not laws:
        return dict(bridges_reformed=0, bridges_not_reformed=0)
    O = yade.wrapper.Omega()
    bodies = O.bodies
    records, targets, incident = [], [], {}
    active_n, active_v = 0, 0.0
    load_count = {}
    for inter in O.interactions:
        g, ph = inter.geom, inter.phys
        geo = (tuple(g.normal), tuple(g.contactPoint)) if g is not None else None
        fields = _phys_fields(ph) if isinstance(ph, ViscElPhys) else None
        if ph is not None and fields is None:
            raise CheckpointError(f"reform_liquid_bridges: interaction {inter.id1}-{inter.id2} has a "
                                  f"{type(ph).__name__}, whose state this function does not restore")
        rec = [inter, g, ph, inter.iterMadeReal, geo, fields]
        records.append(rec)
        for x in (inter.id1, inter.id2):
            incident.setdefault(x, []).append(rec)
        if isinstance(ph, ViscElCapPhys):
            if ph.liqBridgeActive:
                active_n += 1
                active_v += ph.Vb
            if ph.liqBridgeCreated:
                a, b = inter.id1, inter.id2
                choices = [x for x in (a, b) if isinstance(bodies[x].shape, Sphere)]
                # move the grain that has moved least so far (fewer rounds)
                mover = min(choices, key=lambda x: load_count.get(x, 0))
                load_count[mover] = load_count.get(mover, 0) + 1
                targets.append((rec, mover, b if mover == a else a))
    info = dict(bridges_reformed=0, bridges_not_reformed=0, active_at_load=active_n,
                active_volume_at_load=active_v)
    if not targets:
        return info
    subdomains = {b.id: b.subdomain for b in bodies if b is not None}
    outside = max(subdomains.values(), default=0) + 1
    reformed = failed = rounds = 0
    t0 = time.time()
    try:
        for b in bodies:
            if b is not None:
                b.subdomain = outside
        remaining = targets
        while remaining:
            chosen, movers, anchors, rest = [], set(), set(), []
            for t in remaining:
                _, m, a = t
                if m in movers or m in anchors or a in movers:
                    rest.append(t)
                else:
                    chosen.append(t)
                    movers.add(m)
                    anchors.add(a)
            members = movers | anchors
            positions = {m: tuple(bodies[m].state.pos) for m in movers}
            for rec, m, a in chosen:
                rec[2].liqBridgeCreated = rec[2].liqBridgeActive = False
            for x in members:
                bodies[x].subdomain = subdomains[x]
            for rec, m, a in chosen:
                bodies[m].state.pos = _touching_position(bodies[m], bodies[a])
            interaction_loop()
            for m, pos in positions.items():
                bodies[m].state.pos = pos
            for x in members:
                bodies[x].subdomain = outside
            for rec, m, a in chosen:     # the law's verdict, kept: formed again (R set) or not; never active
                ok = bool(rec[2].liqBridgeCreated)
                rec[5] = tuple((n, ok if n == "liqBridgeCreated" else False if n == "liqBridgeActive" else v)
                               for n, v in rec[5])
                reformed += ok
                failed += not ok
            touched = {id(r): r for x in members for r in incident.get(x, ())}
            for rec in records:       # objects and iterMadeReal back where the loop reset or made them
                inter, g, ph, made, geo, fields = rec
                if g is None:
                    if inter.geom is not None:     # a contact the moved grain made: undone
                        inter.geom = None
                        inter.phys = None
                elif inter.geom is None:
                    inter.geom, inter.phys = g, ph
                    _GIVEN_BACK.append((g, ph))
                inter.iterMadeReal = made
            for rec in touched.values():   # fields back where the loop computed
                inter, g, ph, made, geo, fields = rec
                if geo is not None:
                    g.normal, g.contactPoint = geo
                if fields is not None:
                    for n, v in fields:
                        setattr(ph, n, v)
            if not chosen:
                raise RuntimeError("reform_liquid_bridges: no bridge could be scheduled")
            rounds += 1
            remaining = rest
    finally:
        for i, sd in subdomains.items():
            bodies[i].subdomain = sd
    # the forces the loop added (it ran outside a step) would be added to the next step's: the
    # next ForceResetter does not clear what an explicit loop call left, so take them back exactly
    forces = O.forces
    for b in bodies:
        if b is None:
            continue
        f, t = forces.f(b.id), forces.t(b.id)
        if f != Vector3.Zero or t != Vector3.Zero:
            forces.addF(b.id, -f)
            forces.addT(b.id, -t)
    info.update(bridges_reformed=reformed, bridges_not_reformed=failed, reform_rounds=rounds,
                reform_wall_s=time.time() - t0)
    return info


def bridge_counter_offsets(saved_counts: dict, info: dict, law) -> dict:
    """What to add to a reloaded capillary law's ``NLiqBridg`` and ``VLiqBridg`` (not
    saved: they restart at 0, and :func:`reform_liquid_bridges` leaves every bridge not
    active) so that they go on as in the run that was not interrupted.  At the next step
    that run keeps its active bridges as they are and the reloaded one counts every
    stretched bridge again, so the offset is the count at the checkpoint minus the bridges
    active then, minus what the reforming passes left in the counter."""
    return {"NLiqBridg": saved_counts.get("NLiqBridg", 0) - info.get("active_at_load", 0) - int(law.NLiqBridg),
            "VLiqBridg": saved_counts.get("VLiqBridg", 0.0) - info.get("active_volume_at_load", 0.0)
            - float(law.VLiqBridg)}


def hold_timesteppers() -> tuple:
    """After a load: keep every active GlobalStiffnessTimeStepper off until the next step
    that is a multiple of its update interval; returns that step (None if nothing held).

    The stepper's ``computedOnce`` flag is not saved, so a loaded stepper recomputes the
    step at once instead of at its next scheduled update; holding it off until then and
    switching it on (:func:`release_timesteppers`) gives the same step sizes as the run
    that went on.  Returns ``(step, held steppers)``; ``(None, [])`` when none is held.
    (With no contact at all in the scene at that update, the released stepper sets its
    ``defaultDt`` where the run that went on kept its last step.)"""
    import yade
    from yade.wrapper import GlobalStiffnessTimeStepper
    O = yade.wrapper.Omega()
    held, at = [], None
    for e in O.engines:
        if isinstance(e, GlobalStiffnessTimeStepper) and e.active and not e.dead:
            k = max(int(e.timeStepUpdateInterval), 1)
            nxt = -(-O.iter // k) * k
            if nxt != O.iter:
                if at is not None and nxt != at:
                    continue           # two steppers on other schedules: leave the second one alone
                e.active = False
                held.append(e)
                at = nxt
    return at, held


def release_timesteppers(held):
    """Switch the steppers held by :func:`hold_timesteppers` on again."""
    for e in held:
        e.active = True
