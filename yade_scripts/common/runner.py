"""Run context (parameters from CLI or a yade-batch row), recorder, blow-up guard,
progress line, and the phase loop that every scenario script uses.

Order of use in a scenario script (sections as in a Dedalus example)::

    def main(ctx):                          # ctx: parameters, settings, paths; empty scene
    ... build the scene from silolib meshes and particles ...
    O.engines = engine_list(...)            # includes the PyRunner that calls ctx.tick()
    ctx.outflow, ctx.guard = Outflow(...), BlowUpGuard(...)
    ctx.add_samplers({...named samplers...})   # yade_scripts.common.samplers
    ctx.add_tick_hook(fn)                   # optional: fn() every tick, before the outflow scan
    ctx.run_phase("settle", duration_s=..., until=AtRest(...))   # the PyRunner drives
    ...                                     # record / guard / progress / phase end
    rule = StopRule(ctx.outflow, ...)       # yade_scripts.common.stopping, at the opening
    ctx.run_phase("discharge", duration_s=..., until=rule.until)
    ctx.finish(fields={...}, attrs={...})   # HDF5 written atomically, completed=True

    run_scene("pea_silo", main)             # at the bottom: skips a complete run, exit status

The fields a scene sets or reads are declared (and documented) in
:meth:`RunContext.__init__`.

Checkpoints (:mod:`yade_scripts.common.checkpoint`, docs/CHECKPOINTS.md): the phase loop
writes one every ``--checkpoint-s`` of wall time inside a phase and one at every phase
end; a rerun of the same state_id replays the script, each completed phase's
``run_phase`` call restoring the state its phase ended with, and continues inside the
interrupted phase.  State a scene changes while phases run and that is not a run-context
field (closures' dicts and lists, RNGs, stop rules not given as ``until``) is registered
with ``ctx.keep_state(name=obj)``; engines are looked up by label after a phase (a Python
reference to an engine is stale once a checkpoint is loaded).
"""
from __future__ import annotations

import __main__
import argparse
import math
import json
import os
import platform
import subprocess
import sys
import time
import types

import numpy as np
import yade
from yade import utils

from analysis import io
from yade_scripts.common import vtk
from silolib.params import RunSettings, params_for_level, scenario_params
from silolib.tables import batch_row_from_env, table_row
from yade_scripts.common import checkpoint as ckpt
from yade_scripts.common.engines import bodies_in_scene, count_bodies, count_inside
from yade_scripts.common.scans import ScanSkipper

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class BlowUp(RuntimeError):
    """The simulation left the physically admissible range (energy, overlap, escape)."""


class GrainBalanceError(BlowUp):
    """Grains vanished from the scene without being counted (created > accounted for)."""


class RunCut(Exception):
    """A phase was cut by ``--max-steps`` (testing only): the run stops there, no run file."""


class SkipRun(Exception):
    """The run's file is already complete and --force was not given."""


def software_versions() -> dict:
    import h5py
    try:
        commit = subprocess.run(["git", "-C", REPO_ROOT, "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "-C", REPO_ROOT, "status", "--porcelain"], capture_output=True,
                               text=True, timeout=10).stdout.strip()
        if dirty:
            commit += "+dirty"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"yade": str(yade.config.revision), "numpy": np.__version__, "h5py": h5py.__version__,
            "python": platform.python_version(), "git_commit": commit}


def _parse_cli(argv):
    ap = argparse.ArgumentParser(prog="yade -n -x <scenario>.py", add_help=True)
    ap.add_argument("--level", default=None, help="smoke|quick|reference|full (default: the table row's "
                    "'level' column, else $SILO_LEVEL, else quick)")
    ap.add_argument("--out", default=os.environ.get("SILO_OUT", os.path.join(REPO_ROOT, "results")))
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override one physics parameter (repeatable)")
    ap.add_argument("--force", action="store_true", default=os.environ.get("SILO_FORCE") == "1",
                    help="rerun even if the run file is complete")
    ap.add_argument("--max-steps", type=int, default=int(os.environ.get("SILO_MAX_STEPS", "0")),
                    help="testing only: stop the run at the end of the first phase that reaches this many "
                         "steps (no run file is written; no checkpoint is written or resumed)")
    ap.add_argument("--checkpoint-s", default=None, metavar="SECONDS",
                    help="wall time between two checkpoints inside a phase (phase ends are kept too); 0 = none "
                         f"(default $SILO_CHECKPOINT_S, else {ckpt.DEFAULT_PERIOD_S:g})")
    return ap.parse_args(argv)


class RunContext:
    """State of one run: parameters, settings, paths, recorder, guard and timing."""

    def __init__(self, scenario: str, argv=None):
        self.scenario = scenario
        args = _parse_cli(sys.argv[1:] if argv is None else argv)
        row, run_cols = {}, {}
        batch = os.environ.get("YADE_BATCH", "")
        if batch:
            path, line = batch_row_from_env(batch)
            row, run_cols = table_row(path, line)
        level = args.level or run_cols.get("level") or os.environ.get("SILO_LEVEL") or "quick"
        if args.level and run_cols.get("level") and args.level != run_cols["level"]:
            raise ValueError(f"level: --level {args.level} contradicts the table row's level {run_cols['level']}")
        args.level = level
        for item in args.set:
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set: expected NAME=VALUE, got {item!r}")
            row[name.strip()] = value.strip()
        self.params = params_for_level(scenario, args.level, row)
        _, levels = scenario_params(scenario)
        self.run_options = dict(levels[args.level]["run"])
        try:
            progress_s = float(os.environ.get("SILO_PROGRESS_S", "10"))
        except ValueError:
            raise ValueError(f"SILO_PROGRESS_S: expected seconds, got {os.environ['SILO_PROGRESS_S']!r}") from None
        self.settings = RunSettings(level=args.level,
                                    record_period_s=self.run_options.pop("record_period_s", 0.01),
                                    progress_period_s=progress_s)
        self.max_steps = args.max_steps
        self.out_root = os.path.abspath(args.out)
        self.run_dir = os.path.join(self.out_root, scenario, "runs")
        self.path = os.path.join(self.run_dir, f"{self.params.state_id}.h5")
        try:
            os.makedirs(self.run_dir, exist_ok=True)
        except OSError as e:
            raise ValueError(f"--out: cannot create {self.run_dir}: {e.strerror}") from None
        if not os.access(self.run_dir, os.W_OK):
            raise ValueError(f"--out: output folder {self.run_dir} is not writable")
        # the default period grows with the write time (checkpoint.COST_FACTOR); a period asked
        # for (option or environment) is kept as it is
        self._period_is_default = args.checkpoint_s is None and "SILO_CHECKPOINT_S" not in os.environ
        if args.checkpoint_s is not None:
            self.checkpoint_period_s = ckpt.period_from(args.checkpoint_s, "--checkpoint-s")
        else:
            env_period = os.environ.get("SILO_CHECKPOINT_S", ckpt.DEFAULT_PERIOD_S)
            self.checkpoint_period_s = ckpt.period_from(env_period, "SILO_CHECKPOINT_S")
        self._init_checkpoints(args.force)
        if io.is_complete(self.path, scenario) and not args.force:
            if self._store is not None and self._store.entries():
                self._store.delete_all()     # left by a run killed after writing its file
            raise SkipRun(self.path)
        #: ParaView snapshots (:mod:`yade_scripts.common.vtk`, a run setting: $SILO_VTK_PERIOD_S), or None
        self.vtk = vtk.from_environment(self.out_root, scenario, self.params.state_id)
        self._plan_resume(args.force)
        # ---- set by the scene (every other field is the run loop's own) ----
        #: :class:`~yade_scripts.common.engines.Outflow` that removes and logs discharged
        #: grains (scanned every tick; its grain balance is checked and stored by finish())
        self.outflow = None
        #: :class:`BlowUpGuard` checked every tick (its own period) and at every phase end
        self.guard = None
        #: [kg] mass of the grains added so far by a scene that pours them in batches
        #: (recorded as a series by the scenes that do; 0 for a scene filled at once)
        self.poured_mass = 0.0
        # ---- recorder: {name: (callable, units, long_name)} and the sampled values ----
        self.samplers = {}
        self.samples = {}
        # ---- run loop ----
        self.tick_hooks = []       # callables run every tick before the outflow scan (add_tick_hook)
        self.phase = None          # the running phase: name, t0, iter0, wall0, duration_s, until, ...
        self.phase_log = []        # one entry per finished phase (stored as the ``phases`` attribute)
        #: the exception that stopped the simulation from inside a PyRunner (a tick, or a
        #: scene's own runner through stop_with); run_phase re-raises it
        self.error = None
        self.truncated = False     # a phase was cut by --max-steps: the run file is not complete
        self.energy_laws = None    # Mindlin laws whose energy terms are recorded (smoke level)
        # ---- cost accounting ----
        self.cpu0, self.wall0 = time.process_time(), time.time()
        self.particle_steps = 0    # sum over steps of the particles in the scene (set_particle_count)
        self._n_particles = 0
        self._last_iter = 0
        self._next_record = 0.0
        self._last_progress = 0.0
        __main__._silo_run = self  # the PyRunner's command calls _silo_run.tick()

    # ---- checkpoints ----------------------------------------------------------------
    def _init_checkpoints(self, force: bool):
        """Checkpoint store and bookkeeping (no store with --max-steps: a cut test run)."""
        self._kept = {}              # scene state registered with keep_state (saved, restored in place)
        self._resume = None          # checkpoint.Plan of a resumed run
        self._ckpt_request = False   # set by tick: write a checkpoint when the loop pauses
        self._phase_done = False     # set by tick: the running phase has ended
        self._held = None            # (step, steppers) held off after a load (checkpoint.hold_timesteppers)
        self._energy_offsets = []    # per Mindlin law: its (unsaved) energy sums at the last load
        self._counter_offsets = {}   # {law label: {counter: value}} added to a capillary law's bridge counters
        # phase ends are held in memory until the first checkpoint goes to disk: a run shorter
        # than one period writes nothing (and a kill before it restarts from zero)
        self._pending = []
        self._on_disk = False
        self.checkpoint_stats = dict(written=0, write_wall_s=0.0, write_cpu_s=0.0, last_bytes=0, max_bytes=0,
                                     phase_ends_held=0, hold_wall_s=0.0, hold_cpu_s=0.0)
        self.resumes = []            # one entry per resume (or in-process reload, a test)
        self._cpu_start, self._wall_start = time.process_time(), time.time()
        self._last_checkpoint_wall = time.time()
        # testing only: steps at which the run writes a checkpoint and reloads it in the same
        # process (the reference a resumed run is compared with bit for bit, tests/test_checkpoint.py)
        raw = os.environ.get("SILO_CHECKPOINT_RELOAD_AT", "").strip()
        try:
            self._reload_at = {int(x) for x in raw.split(",") if x.strip()}
        except ValueError:
            raise ValueError(f"SILO_CHECKPOINT_RELOAD_AT: expected step numbers separated by commas, "
                             f"got {raw!r}") from None
        enabled = (self.checkpoint_period_s > 0 or self._reload_at) and not self.max_steps
        folder = ckpt.checkpoint_folder(self.out_root, self.scenario, self.params.state_id)
        self._store = ckpt.Store(folder, self.scenario, self.params.state_id) if enabled or os.path.isdir(folder) \
            else None
        self._writing = bool(enabled)
        self._settings_json = json.loads(json.dumps(dict(level=self.settings.level,
                                                         record_period_s=self.settings.record_period_s,
                                                         run_options=self.run_options)))

    def _plan_resume(self, force: bool):
        """Choose the checkpoint to continue from (none with --force or --max-steps)."""
        if self._store is None or self.max_steps:
            return
        if force:
            if self._store.entries() or self._store.leftovers():
                sys.stderr.write(f"[{self.scenario}] --force: checkpoints of this run discarded "
                                 f"({self._store.folder})\n")
                self._store.delete_all()
            return

        def same_settings(meta):
            if meta.get("settings") != self._settings_json:
                raise ckpt.CheckpointError(
                    f"checkpoint {meta.get('seq')} in {self._store.folder}: written with run settings "
                    f"{meta.get('settings')}, this run has {self._settings_json}; rerun with the same level or "
                    f"with --force (starts from zero)")

        plan, messages = self._store.plan_resume(check_meta=same_settings)
        for m in messages:
            sys.stderr.write(f"[{self.scenario}] {m}\n")
        self._resume = plan
        self._on_disk = plan is not None
        if plan is not None:
            sys.stderr.write(f"[{self.scenario}] resuming from checkpoint {plan.point.path} (phase "
                             f"{plan.point.phase_name!r}, t = {plan.meta.get('time_s', float('nan')):.6g} s, "
                             f"step {plan.meta.get('iter')}): the scene script is replayed, completed phases "
                             f"restored from their end checkpoints\n")
        sys.stderr.flush()

    def keep_state(self, **objects):
        """Register scene state that changes while phases run (a dict or list a closure
        fills, a numpy Generator, a stop rule that is not the phase's ``until``): saved
        with every checkpoint and restored in place when the run resumes.  Register right
        after creating it, before the next ``run_phase``; names are unique."""
        for name, obj in objects.items():
            if name in self._kept:
                raise ValueError(f"keep_state: {name!r} is registered twice")
            self._kept[name] = obj

    def _state_roots(self, until):
        """Everything a checkpoint saves besides the scene: the run loop's own fields, the
        outflow, the guard, the object behind the phase's ``until`` (a stop rule's
        bound method, a callable object such as AtRest) and the scene's kept state."""
        owner = None
        if until is not None:
            bound = getattr(until, "__self__", None)
            if bound is not None and not isinstance(bound, types.ModuleType):
                owner = bound
            elif (not isinstance(until, (types.FunctionType, types.BuiltinFunctionType))
                  and hasattr(until, "__dict__")):
                owner = until
        run = dict(samples=self.samples,
                   phase=None if self.phase is None else {k: v for k, v in self.phase.items() if k != "until"},
                   phase_log=self.phase_log, particle_steps=self.particle_steps, n_particles=self._n_particles,
                   last_iter=self._last_iter, next_record=self._next_record, poured_mass=self.poured_mass,
                   energy_totals=self._mindlin_sums(), law_counters=self._bridge_counters(),
                   engine_timings=ckpt.engine_timings(),
                   cpu_s=time.process_time() - self.cpu0, wall_s=time.time() - self.wall0,
                   checkpoint_stats=self.checkpoint_stats, resumes=self.resumes)
        return dict(run=run, outflow=self.outflow, guard=self.guard, until=owner, kept=self._kept)

    def _checkpoint_due(self, O) -> bool:
        if O.iter + 1 in self._reload_at:
            return True
        return (self._writing and self.checkpoint_period_s > 0
                and time.time() - self._last_checkpoint_wall >= self.effective_period_s())

    def effective_period_s(self) -> float:
        """The checkpoint period in use [s]: the asked one, or at the default at least
        COST_FACTOR times the wall time of the last write (a large scene is checkpointed
        less often, so that checkpoints stay below 2 % of the run)."""
        if not self._period_is_default:
            return self.checkpoint_period_s
        last = self.checkpoint_stats.get("last_write_wall_s", 0.0)
        return max(self.checkpoint_period_s, ckpt.COST_FACTOR * last)

    def _write_checkpoint(self, kind: str):
        """Write a checkpoint now (the loop is paused between two steps).  A phase end
        before the first checkpoint on disk is held in memory, and written with it.  A
        failed write (disk full, ...) is reported and the run goes on."""
        if not self._writing or self.truncated:
            return
        O = yade.wrapper.Omega()
        held = self._held[1] if self._held is not None else []
        for e in held:        # a phase that ended while a stepper is held: saved as it will be
            e.active = True
        try:
            self._write_checkpoint_now(kind, O)
        finally:
            for e in held:
                e.active = False

    def _write_checkpoint_now(self, kind, O):
        names = [e["name"] for e in self.phase_log] + ([self.phase["name"]] if kind == ckpt.INSIDE else [])
        tree = ckpt.capture(self._state_roots(self.phase["until"]))
        meta = dict(phase_names=names, iter=int(O.iter), time_s=float(O.time), dt_s=float(O.dt),
                    settings=self._settings_json, params=self.params.as_dict(), n_threads=int(O.numThreads),
                    git_commit=self._git_commit(), n_body_slots=len(O.bodies), n_interactions=len(O.interactions),
                    n_real_interactions=int(O.interactions.countReal()), run_wall_s=time.time() - self.wall0,
                    run_cpu_s=time.process_time() - self.cpu0)
        if kind == ckpt.END and not self._on_disk and O.iter not in self._reload_at:
            t0, c0 = time.time(), time.process_time()
            self._pending.append(dict(kind=kind, index=len(names) - 1, name=names[-1], state=ckpt.dumps(tree),
                                      meta=meta, scene=ckpt.scene_bytes()))
            st = self.checkpoint_stats
            st["phase_ends_held"] += 1
            st["hold_wall_s"] += time.time() - t0
            st["hold_cpu_s"] += time.process_time() - c0
            return
        try:
            while self._pending:     # the phase ends held in memory go first
                held = self._pending[0]
                entry, size = self._store.write(held["kind"], held["index"], held["name"], held["state"],
                                                held["meta"], scene_bytes=held["scene"])
                self._count_write(entry, size)
                self._pending.pop(0)
            entry, size = self._store.write(kind, len(names) - 1, names[-1], tree, meta)
        except Exception as e:   # disk full, permissions, YADE's own I/O error: the run matters more
            sys.stderr.write(f"[{self.scenario}] WARNING: checkpoint not written ({e}); the run goes on\n")
            self._last_checkpoint_wall = time.time()
            return
        self._on_disk = True
        self._store.prune()
        self._count_write(entry, size)
        self._last_checkpoint_wall = time.time()
        if O.iter in self._reload_at:   # testing only: continue from the file just written
            self._reload_at.discard(O.iter)
            meta, state = self._store.read(entry)
            self._restore_checkpoint(entry, meta, state, self.phase["until"], continuing=True, in_process=True)

    def _count_write(self, entry, size):
        with open(os.path.join(entry.path, ckpt.META_FILE)) as f:
            written = json.load(f)
        st = self.checkpoint_stats
        st["written"] += 1
        st["write_wall_s"] += written["write_wall_s"]
        st["write_cpu_s"] += written["write_cpu_s"]
        st["last_bytes"] = size
        st["max_bytes"] = max(st["max_bytes"], size)
        st["last_write_wall_s"] = written["write_wall_s"]

    def _git_commit(self) -> str:
        if not hasattr(self, "_commit"):
            self._commit = software_versions()["git_commit"]
        return self._commit

    def _resume_phase(self, index: int, name: str, until):
        """A resumed run at the ``run_phase`` call of phase ``index``: None (nothing to
        restore: run the phase), "completed" (the phase had ended: its end state is
        restored) or "inside" (the phase was interrupted: its state is restored and it
        goes on)."""
        plan = self._resume
        if plan is None or plan.consumed:
            return None
        names = plan.meta["phase_names"]
        if index >= len(names) or names[index] != name:
            raise ckpt.CheckpointError(
                f"checkpoint {plan.point.path}: the scene's phase {index} is {name!r}, the checkpoint's is "
                f"{names[index] if index < len(names) else None!r} (scene script changed since the checkpoint); "
                f"rerun with --force (starts from zero)")
        if index in plan.ends:
            entry, meta, state = plan.ends[index]
            continuing = plan.point.kind == ckpt.END and index == plan.point.phase_index
            self._restore_checkpoint(entry, meta, state, until, continuing=continuing)
            plan.consumed = continuing
            return "completed"
        self._restore_checkpoint(plan.point, plan.meta, plan.state, until, continuing=True)
        plan.consumed = True
        return "inside"

    def _restore_checkpoint(self, entry, meta, state, until, *, continuing: bool, in_process: bool = False):
        """Load a checkpoint's scene and restore the run's Python state in place.
        ``continuing``: the run goes on from here (else the replay only reads the state
        between two phases and loads the next checkpoint): liquid bridges and time
        steppers are made safe to continue, costs and timers taken over."""
        O = yade.wrapper.Omega()
        t0 = time.time()
        ckpt.load_scene(os.path.join(entry.path, ckpt.SCENE_FILE))
        have, saved = sorted(self._kept), sorted(ckpt.root_keys(state, "kept"))
        if have != saved:
            raise ckpt.CheckpointError(f"checkpoint {entry.path}: holds scene state {saved}, the scene registers "
                                       f"{have} at this point (scene script changed since the checkpoint); "
                                       f"rerun with --force (starts from zero)")
        live = self._state_roots(until)
        ckpt.restore(live, state)
        run = live["run"]
        self.samples, self.phase, self.phase_log = run["samples"], run["phase"], run["phase_log"]
        if self.phase is not None:
            self.phase["until"] = until
        self.particle_steps, self._n_particles = run["particle_steps"], run["n_particles"]
        self._last_iter, self._next_record = run["last_iter"], run["next_record"]
        self.poured_mass = run["poured_mass"]
        self._energy_offsets = run["energy_totals"]   # the loaded laws' sums restart at zero
        self._counter_offsets = {k: dict(v) for k, v in run["law_counters"].items()}   # the same for the counters
        self.checkpoint_stats, self.resumes = run["checkpoint_stats"], run["resumes"]
        ckpt.restore_engine_timings(run["engine_timings"])
        self.energy_laws = _mindlin_laws() if O.trackEnergy else []
        if not continuing:
            return
        bridges = {}
        for loop in (e for e in O.engines if isinstance(e, yade.wrapper.InteractionLoop)):
            info = ckpt.reform_liquid_bridges(loop)
            bridges = {k: bridges.get(k, 0) + info.get(k, 0)
                       for k in ("bridges_reformed", "bridges_not_reformed", "reform_rounds", "reform_wall_s")}
            for law in _capillary_laws(loop):
                self._counter_offsets[law.label] = ckpt.bridge_counter_offsets(
                    run["law_counters"].get(law.label, {}), info, law)
        at, held = ckpt.hold_timesteppers()
        self._held = (at, held) if held else None
        if self.phase is not None:   # the progress line's rate counts from here
            self.phase.update(wall0=time.time(), iter0=O.iter)
        self.cpu0 = time.process_time() - run["cpu_s"]
        self.wall0 = time.time() - run["wall_s"]
        st = self.checkpoint_stats      # the checkpoint read here was written after its state was taken
        st["written"] += 1
        st["write_wall_s"] += meta.get("write_wall_s", 0.0)
        st["write_cpu_s"] += meta.get("write_cpu_s", 0.0)
        self.resumes.append(dict(checkpoint=entry.name, kind=entry.kind, phase=entry.phase_name, iter=int(O.iter),
                                 time_s=float(O.time), in_process=in_process, load_wall_s=time.time() - t0,
                                 replay_wall_s=time.time() - self._wall_start,
                                 replay_cpu_s=time.process_time() - self._cpu_start, **bridges))
        self._last_checkpoint_wall = time.time()
        if not in_process:
            sys.stderr.write(f"[{self.scenario}] resumed at t = {O.time:.6g} s (step {O.iter}) in phase "
                             f"{entry.phase_name!r} after {time.time() - self._wall_start:.1f} s of replay"
                             + (f"; {bridges['bridges_reformed']} liquid bridges formed again"
                                if bridges.get("bridges_reformed") else "")
                             + (f", {bridges['bridges_not_reformed']} could not be (dropped)"
                                if bridges.get("bridges_not_reformed") else "") + "\n")
            sys.stderr.flush()

    def _run_until_pause(self, O):
        """``O.run()`` until the loop pauses for the phase end, an error or a checkpoint;
        a time stepper held after a load is switched on at its step on the way."""
        while True:
            if self._held is not None and O.iter >= self._held[0]:
                ckpt.release_timesteppers(self._held[1])
                self._held = None
            O.stopAtIter = self._held[0] if self._held is not None else 0
            O.run()
            O.wait()
            O.stopAtIter = 0
            if self._held is not None and O.iter >= self._held[0]:
                ckpt.release_timesteppers(self._held[1])
                self._held = None
                if self.error is None and not self._phase_done and not self._ckpt_request:
                    continue     # stopped only to switch the stepper on
            return

    # ---- recorder -----------------------------------------------------------------
    def add_samplers(self, samplers: dict):
        """``{name: (callable -> float or array, units, long_name)}``; sampled every
        ``settings.record_period_s`` of simulated time."""
        for name, (fn, units, long_name) in samplers.items():
            self.samplers[name] = (fn, units, long_name)
            self.samples[name] = []
        self.samples.setdefault("time", [])

    def sample(self):
        O = yade.wrapper.Omega()
        self.samples["time"].append(O.time)
        for name, (fn, _, _) in self.samplers.items():
            self.samples[name].append(np.asarray(fn(), float))

    # ---- loop ---------------------------------------------------------------------
    def add_tick_hook(self, fn):
        """Call ``fn()`` every tick (every hook period of steps), after the work count and
        before the outflow scan: it sees the grains the scan is about to remove (e.g. to
        accumulate a force between two records).  Hooks run in the order added."""
        self.tick_hooks.append(fn)

    def stop_with(self, error: BaseException):
        """Stop the simulation from a scene's own PyRunner (outside ``tick``): the
        running phase ends and ``run_phase`` raises ``error``."""
        self.error = error
        stop_after_this_step(yade.wrapper.Omega())

    def tick(self):
        """Called by the PyRunner every hook period, in this order: count work, the tick
        hooks, the outflow scan, the recorder, the guard, the progress line, the phase's
        end (duration, ``until()``, --max-steps)."""
        try:
            O = yade.wrapper.Omega()
            steps = O.iter - self._last_iter
            self._last_iter = O.iter
            self.particle_steps += steps * self.n_particles()
            for hook in self.tick_hooks:
                hook()
            if self.outflow is not None:
                self.outflow(on_early_exit=self._closed_outlet_leak if self.guard is not None else None)
                self._n_particles = len(self.outflow.grain_ids)
            if O.time >= self._next_record - 1e-12:
                self.sample()
                self._next_record = O.time + self.settings.record_period_s
            if self.vtk is not None:
                self.vtk.periodic()
            if self.guard is not None:
                if self.outflow is not None:
                    self.guard.exempt = self.outflow.passed_outlet_plane
                self.guard.check()
            self._progress(O)
            ph = self.phase
            if ph is not None:
                done = O.time - ph["t0"] >= ph["duration_s"]
                if ph["until"] is not None and O.time - ph["t0"] >= ph["min_duration_s"] and ph["until"]():
                    done = True
                    ph["reason"] = "condition"
                if self.max_steps and O.iter - ph["iter0"] >= self.max_steps:
                    done = True
                    ph["reason"] = "max_steps"
                    self.truncated = True
                if done:
                    self._phase_done = True
                    stop_after_this_step(O)
                elif self._store is not None and self._checkpoint_due(O):
                    self._ckpt_request = True   # written by run_phase between two steps
                    stop_after_this_step(O)
        except Exception as e:  # stop the simulation, re-raised in run_phase
            self.stop_with(e)

    def _closed_outlet_leak(self, i, p):
        """Called by the outflow scan for a grain below the exit level before the outlet
        opens (``outflow.counting`` False: every scenario removes the lid and starts
        counting together): it went through the closed lid or a wall — a leak (soft
        contact, too large a step, a hole in the mesh)."""
        O = yade.wrapper.Omega()
        raise BlowUp(f"blow-up at t={O.time:.6g} s (iter {O.iter}): grain {i} left the silo before the "
                     f"outlet opened (through the closed lid or a wall): position ({p[0]:.4g}, {p[1]:.4g}, "
                     f"{p[2]:.4g}) m, below the exit level z = {self.outflow.z_exit:.4g} m")

    def n_particles(self) -> int:
        return self._n_particles

    def set_particle_count(self, n: int):
        self._n_particles = int(n)

    def _progress(self, O):
        now = time.time()
        if now - self._last_progress < self.settings.progress_period_s:
            return
        self._last_progress = now
        ph = self.phase or {}
        frac = (O.time - ph.get("t0", 0.0)) / max(ph.get("duration_s", 1.0), 1e-300)
        rate = (O.iter - ph.get("iter0", 0)) / max(now - ph.get("wall0", now), 1e-9)
        remaining = max(ph.get("duration_s", 0.0) - (O.time - ph.get("t0", 0.0)), 0.0) / O.dt
        eta = remaining / rate if rate > 0 else float("nan")
        # a discharge that may stop early (blocked, emptied) says how far it has come
        out = (f", {len(self.outflow.exit_id)} of {self.outflow.n_created} grains out"
               if self.outflow is not None and self.outflow.counting else "")
        sys.stderr.write(f"[{self.scenario} {self.params.state_id[:8]}] {ph.get('name', '?')}: "
                         f"t={O.time:.3f} s ({100 * min(frac, 1):.0f} % of max){out}, "
                         f"{rate:.0f} steps/s, ETA <= {eta:.0f} s\n")
        sys.stderr.flush()

    def run_phase(self, name: str, duration_s: float, until=None, min_duration_s: float = 0.0, at_end=None):
        """Run until ``duration_s`` of simulated time passes or ``until()`` is true
        (checked every hook period after ``min_duration_s``).  Returns the reason.

        ``at_end()``, if given, is called once the phase has ended, before its end
        checkpoint is written: the place to read forces or interactions of the phase's
        final state into registered state (``keep_state``).  A loaded checkpoint has no
        forces until its next step, so code after ``run_phase`` must not read them; a
        resumed run skips ``at_end`` of a completed phase and gets its values back from
        that phase's end checkpoint."""
        O = yade.wrapper.Omega()
        if self.settings.level == "smoke" and not O.trackEnergy:
            O.trackEnergy = True   # energy budget of the smoke runs (reported in the run file)
        O.timingEnabled = True     # per-engine time: where the CPU goes (engine_time_s in the run file)
        resumed = self._resume_phase(len(self.phase_log), name, until)
        if resumed == "completed":
            return self.phase_log[-1]["reason"]
        if resumed is None:
            self.phase = dict(name=name, t0=O.time, iter0=O.iter, wall0=time.time(),
                              duration_s=float(duration_s), until=until,
                              min_duration_s=float(min_duration_s), reason="duration")
        if self.energy_laws is None:
            self.energy_laws = _mindlin_laws() if O.trackEnergy else []
            for law in self.energy_laws:
                law.calcEnergy = True   # Mindlin's own terms: elastic, friction, damping
        self._phase_done = self._ckpt_request = False
        if not self.truncated:
            if self.guard is not None and resumed is None:
                # one step, then a check: the collider has built the contacts of grains created
                # overlapping (or of a new batch) before any contact force has pushed them apart
                O.step()
                if self.error is None:
                    self.guard.check(force=True)
            while self.error is None:
                self._run_until_pause(O)
                if self._ckpt_request and self.error is None and not self._phase_done:
                    if self._held is not None:
                        continue          # written once the held time stepper is on again
                    self._ckpt_request = False
                    self._write_checkpoint(ckpt.INSIDE)
                    continue
                break
        self._ckpt_request = False
        if self.vtk is not None:
            self.vtk.phase_end(name, error=self.error)
        if self.error is not None:
            raise self.error
        if self.guard is not None:
            self.guard.check(force=True)   # every phase ends on a checked state
        if at_end is not None:
            at_end()
        entry = dict(name=name, t_start_s=self.phase["t0"], t_end_s=O.time,
                     reason=self.phase["reason"] if not self.truncated else "max_steps")
        if O.trackEnergy:
            entry["energy_J"] = self.energy_terms()
        self.phase_log.append(entry)
        if self.truncated:
            raise RunCut(f"phase {name!r} cut after {self.max_steps} steps by --max-steps (a test of the "
                         f"start only): the run stops here, no run file is written")
        self._write_checkpoint(ckpt.END)
        return self.phase_log[-1]["reason"]

    def energy_terms(self) -> dict:
        """YADE's energy tracker (cumulative since the first phase; YADE's sign convention:
        ``gravWork`` < 0 when gravity did positive work) plus, for Hertz-Mindlin, the
        law's own terms: current normal elastic energy ``mindlin_normElast``, shear
        elastic energy accumulated by increments ``mindlin_shearElast``, and the
        cumulative dissipation by sliding and by normal and shear damping.
        ``balance_residual`` = sum of all terms (0 for a closed budget), only with
        Hertz-Mindlin: the ViscEl laws track no elastic or dissipated energy, so their
        sum would only be the untracked part."""
        O = yade.wrapper.Omega()
        out = {k: float(v) for k, v in O.energy.items()}
        for law, sums in zip(self.energy_laws or [], self._mindlin_sums()):
            out["mindlin_normElast"] = out.get("mindlin_normElast", 0.0) + float(law.normElastEnergy())
            for key, value in sums.items():
                out[key] = out.get(key, 0.0) + value
        if self.energy_laws:
            out["balance_residual"] = float(sum(out.values()))
        return out

    def law_counter(self, label: str, name: str) -> float:
        """A counter of the law labelled ``label`` (a capillary law's ``NLiqBridg``,
        ``VLiqBridg``) as if the run had never been reloaded (YADE does not save them)."""
        from yade_scripts.common.engines import labelled
        return getattr(labelled(label), name) + self._counter_offsets.get(label, {}).get(name, 0)

    def _bridge_counters(self) -> dict:
        """{label: {counter: value as law_counter gives it}} of the scene's capillary laws."""
        O = yade.wrapper.Omega()
        out = {}
        for loop in (e for e in O.engines if isinstance(e, yade.wrapper.InteractionLoop)):
            for law in _capillary_laws(loop):
                off = self._counter_offsets.get(law.label, {})
                out[law.label] = {n: getattr(law, n) + off.get(n, 0) for n in ("NLiqBridg", "VLiqBridg")}
        return out

    def _mindlin_sums(self) -> list:
        """Per Mindlin law: its cumulative energy terms (YADE does not save them: a loaded
        law restarts from zero, so the sums at the last load are added)."""
        out = []
        for k, law in enumerate(self.energy_laws or []):
            off = self._energy_offsets[k] if k < len(self._energy_offsets) else {}
            out.append({"mindlin_shearElast": off.get("mindlin_shearElast", 0.0) + float(law.shearEnergy),
                        "mindlin_frictionDissip": off.get("mindlin_frictionDissip", 0.0)
                        + float(law.frictionDissipation),
                        "mindlin_normDampDissip": off.get("mindlin_normDampDissip", 0.0)
                        + float(law.normDampDissip),
                        "mindlin_shearDampDissip": off.get("mindlin_shearDampDissip", 0.0)
                        + float(law.shearDampDissip)})
        return out

    # ---- output -------------------------------------------------------------------
    def finish(self, *, fields: dict | None = None, attrs: dict | None = None,
               extra_series: dict | None = None):
        """Write the run file atomically; ``completed`` unless a test cut the run."""
        O = yade.wrapper.Omega()
        if self._resume is not None and not self._resume.consumed:
            raise ckpt.CheckpointError(f"checkpoint {self._resume.point.path}: the scene finished without "
                                       f"reaching its phase {self._resume.point.phase_index} (scene script "
                                       f"changed since the checkpoint); rerun with --force (starts from zero)")
        if self._reload_at:
            raise ValueError(f"SILO_CHECKPOINT_RELOAD_AT: step(s) {sorted(self._reload_at)} never reached")
        ts = {"time": io.Series(np.array(self.samples["time"]), "s", "simulated time")}
        for name, (_, units, long_name) in self.samplers.items():
            ts[name] = io.Series(np.array(self.samples[name]), units, long_name)
        for name, s in (extra_series or {}).items():
            ts[name] = s
        cpu = time.process_time() - self.cpu0
        wall = time.time() - self.wall0
        all_attrs = dict(cpu_time_s=cpu, wall_time_s=wall, particle_steps=int(self.particle_steps),
                         particle_steps_per_s=self.particle_steps / max(cpu, 1e-9),
                         n_steps=int(O.iter), timestep_s=float(O.dt), n_threads=int(O.numThreads),
                         phases=self.phase_log, host_cores=os.cpu_count(),
                         checkpoint_period_s=self.checkpoint_period_s,
                         checkpoint_period_used_s=self.effective_period_s(),
                         checkpoints=dict(self.checkpoint_stats),
                         resumes=self.resumes)
        all_attrs.update(engine_times(O))
        if self.vtk is not None:
            all_attrs.update(self.vtk.attrs(self.out_root))
        if O.trackEnergy:
            all_attrs["energy_terms_J"] = self.energy_terms()
            all_attrs["energy_note"] = ("YADE energy tracker, cumulative since the first phase (also at the "
                                        "end of every phase: phases[].energy_J); Hertz-Mindlin adds the law's "
                                        "elastic and dissipated terms (mindlin_*); grains removed from the "
                                        "scene take their kinetic and potential energy with them, so the sum "
                                        "does not close once grains leave")
        if self.outflow is not None:
            bal = self.outflow.balance()
            check_grain_balance(bal, self.outflow, self.scenario)   # raises when grains were lost
            all_attrs["grain_balance"] = bal
            all_attrs["grain_balance_ok"] = bool(bal["ok"])
        all_attrs.update(attrs or {})
        rec = io.RunRecord(scenario=self.scenario, state_id=self.params.state_id,
                           params=self.params.as_dict(), settings=dict(level=self.settings.level,
                                                                       record_period_s=self.settings.record_period_s,
                                                                       **self.run_options),
                           time_series=ts, fields=fields or {}, attrs=all_attrs,
                           versions=software_versions(), completed=not self.truncated)
        io.write_run(self.path, rec)
        if rec.completed and self._store is not None:
            self._store.delete_all()     # the run file is complete: its checkpoints are no longer needed
        sys.stderr.write(f"[{self.scenario}] wrote {self.path} ({'complete' if rec.completed else 'INCOMPLETE (test cut)'}; "
                         f"{cpu:.1f} CPU s, {all_attrs['particle_steps_per_s']:.3g} particle-steps/s)\n")
        return self.path


def engine_times(O) -> dict:
    """Time spent in each engine of the current engine list [s] (YADE's ``execTime`` with
    ``O.timingEnabled``; engines of the same name summed) and the share of the Python
    hooks (every ``PyRunner``: our recorder, guard, outflow scan, pouring) in their sum,
    ``python_hook_time_fraction`` — this package's overhead over a bare YADE run."""
    times = {}
    hooks = 0.0
    for e in O.engines:
        name = e.label or type(e).__name__
        t = float(getattr(e, "execTime", 0)) * 1e-9
        times[name] = times.get(name, 0.0) + t
        if isinstance(e, yade.wrapper.PyRunner):
            hooks += t
    total = sum(times.values())
    return dict(engine_time_s=times, python_hook_time_fraction=hooks / total if total > 0 else float("nan"))


def stop_after_this_step(O):
    """Ask YADE's loop to stop once the current step is complete, from an engine of that
    step.  ``O.pause()`` there only clears the loop's flag: ``O.wait()`` in the main
    thread then returns while the engines after the caller (a scene's pour, ring
    accumulator) and the step's own end (iter, time) are still running, and a
    checkpoint or a phase end read half a step.  YADE checks ``stopAtIter`` after the
    whole step (``SimulationFlow::singleAction``)."""
    O.stopAtIter = O.iter + 1


class BlowUpGuard:
    """Stops a run with a message when it leaves the admissible range.

    kinetic energy > ``max_kinetic_energy_J``; largest overlap / radius >
    ``max_overlap_ratio``; a grain outside ``box = (lo, hi)`` other than through the
    outflow region (``allowed_below_z``: grains below this z are leaving through the
    outlet); any NaN position.  ``period`` in calls of ``check`` (hook periods); the
    run loop also checks at the end of every phase, so a blow-up is caught within
    ``period`` hook periods or at the phase end, whichever comes first.  Every phase
    also starts with one step followed by a check, so grains created overlapping (at
    the start or in a new batch) are caught at once, before their contacts push them
    apart.  Before the outlet opens (``Outflow.counting`` False) the run loop also stops
    the run when a grain reaches the exit level: it went through the closed lid or a
    wall.  Each message says what and where: the fastest grain (energy), the two
    bodies and the contact point (overlap), the grain and its position (escape, NaN).
    """

    def __init__(self, *, max_kinetic_energy_J: float, max_overlap_ratio: float = 0.25,
                 box=None, allowed_below_z: float = -math.inf, grain_ids=None, period: int = 5):
        self.max_ke = float(max_kinetic_energy_J)
        self.max_overlap = float(max_overlap_ratio)
        self.box = box
        self.allowed_below_z = allowed_below_z
        self.grain_ids = grain_ids
        self.period = int(period)
        self.exempt = set()   # grains that left through the outlet (set by the run loop)
        self._n = 0
        # the box loop runs only when more bodies are outside the box than static ones
        # (counted in C++; a NaN position is outside)
        self.skipper = ScanSkipper()

    def check(self, force: bool = False):
        self._n += 1
        if self._n % self.period and not force:
            return
        O = yade.wrapper.Omega()
        ke = utils.kineticEnergy()
        if not math.isfinite(ke):
            raise BlowUp(f"blow-up at t={O.time:.6g} s (iter {O.iter}): kinetic energy {ke} J; "
                         + self._non_finite(O))
        if ke > self.max_ke:
            raise BlowUp(f"blow-up at t={O.time:.6g} s (iter {O.iter}): kinetic energy {ke:.4g} J "
                         f"exceeds the bound {self.max_ke:.4g} J (time step {O.dt:.3g} s too large?); "
                         + self._fastest(O))
        ov = utils.maxOverlapRatio() if len(O.interactions) else 0.0
        if not math.isfinite(ov) or ov > self.max_overlap:
            raise BlowUp(f"blow-up at t={O.time:.6g} s (iter {O.iter}): largest overlap/radius "
                         f"{ov:.3g} exceeds {self.max_overlap} (stiffness too low, step too large or "
                         f"grains created overlapping); " + self._deepest_contact(O))
        if self.box is not None and self.grain_ids is not None:
            lo, hi = self.box
            (x0, y0, z0), (x1, y1, z1) = lo, hi
            # the C++ count is strict at the faces, the loop below inclusive: a grain exactly
            # on a face counts as outside here and makes the loop run
            outside = count_bodies() - count_inside(lo, hi)
            if not force and self.skipper.skip(outside):
                return
            below, exempt = self.allowed_below_z, self.exempt
            n_out = 0
            for i, b in bodies_in_scene(self.grain_ids, O.bodies):
                p = b.state.pos
                x, y, z = p[0], p[1], p[2]
                if x0 < x < x1 and y0 < y < y1 and z0 < z < z1:
                    continue                      # inside (false for NaN)
                n_out += 1
                if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1:
                    continue                      # on a face: inside
                if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                    raise BlowUp(f"grain {i}: position is NaN at t={O.time:.6g} s (iter {O.iter})")
                if z < below or i in exempt:
                    continue
                raise BlowUp(f"grain {i} escaped the walls at t={O.time:.6g} s (iter {O.iter}): position "
                             f"({x:.4g}, {y:.4g}, {z:.4g}) m outside the box "
                             f"{tuple(lo)}–{tuple(hi)} m (gap in a wall, or pushed through one)")
            self.skipper.scanned(outside, n_out)

    def _bodies(self, O):
        ids = self.grain_ids if self.grain_ids is not None else range(len(O.bodies))
        for i, b in bodies_in_scene(ids, O.bodies):
            if not b.isClumpMember and b.dynamic:
                yield i, b

    def _non_finite(self, O) -> str:
        for i, b in self._bodies(O):
            s = b.state
            if not all(math.isfinite(c) for c in tuple(s.pos) + tuple(s.vel)):
                return f"grain {i} has position ({s.pos[0]:.4g}, {s.pos[1]:.4g}, {s.pos[2]:.4g}) m, velocity {tuple(s.vel)}"
        return "no grain with a non-finite position or velocity found"

    def _fastest(self, O) -> str:
        best = None
        for i, b in self._bodies(O):
            v = b.state.vel.norm()
            if best is None or v > best[0]:
                best = (v, i, b.state.pos)
        if best is None:
            return "no grain found"
        v, i, p = best
        return f"fastest grain {i} at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m with |v| = {v:.4g} m/s"

    def _deepest_contact(self, O) -> str:
        """The sphere-sphere contact with the largest overlap / equivalent radius (as
        ``utils.maxOverlapRatio``): which bodies and where."""
        best = None
        for I in O.interactions:
            if not I.isReal:
                continue
            g = I.geom
            r1 = getattr(O.bodies[I.id1].shape, "radius", None)
            r2 = getattr(O.bodies[I.id2].shape, "radius", None)
            if r1 is None or r2 is None or not hasattr(g, "penetrationDepth"):
                continue
            ratio = g.penetrationDepth / (2 * r1 * r2 / (r1 + r2))
            if best is None or ratio > best[0]:
                best = (ratio, I.id1, I.id2, g.contactPoint)
        if best is None:
            return "contact not found"
        ratio, i, j, c = best
        return f"bodies {i} and {j} overlap by {ratio:.3g} at ({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}) m"


def check_grain_balance(bal: dict, outflow, scenario: str):
    """Refuse the run when grains were lost (created > in scene + discharged + removed +
    left uncounted, or tracked grains missing from the scene): its discharge numbers
    would be wrong.  When more grains are accounted for than were registered as created
    (a scene that added grains without ``Outflow.add``), the bookkeeping is flagged
    (``grain_balance_ok`` False, a warning) but the run kept: no grain is missing."""
    if bal["ok"]:
        return
    O = yade.wrapper.Omega()
    vanished = sorted(i for i in outflow.grain_ids if O.bodies[i] is None)
    accounted = bal["in_scene"] + bal["discharged"] + bal["removed"] + bal["left_uncounted"]
    if vanished or bal["created"] > accounted:
        shown = ", ".join(map(str, vanished[:10])) + (" …" if len(vanished) > 10 else "")
        raise GrainBalanceError(
            f"grain balance does not close: created {bal['created']}, in scene {bal['in_scene']} + "
            f"discharged {bal['discharged']} + removed {bal['removed']} + left uncounted "
            f"{bal['left_uncounted']} = {accounted}; "
            + (f"{len(vanished)} tracked grain(s) vanished from the scene uncounted (ids {shown})"
               if vanished else f"{bal['created'] - accounted} grain(s) lost")
            + "; no run file written")
    sys.stderr.write(f"[{scenario}] WARNING: grain balance does not close (more grains accounted for "
                     f"than registered as created: grains added without Outflow.add?): {bal}\n")


def _capillary_laws(loop):
    from yade.wrapper import Law2_ScGeom_ViscElCapPhys_Basic
    return [f for f in loop.lawDispatcher.functors if isinstance(f, Law2_ScGeom_ViscElCapPhys_Basic)]


def _mindlin_laws():
    from yade.wrapper import InteractionLoop, Law2_ScGeom_MindlinPhys_Mindlin
    O = yade.wrapper.Omega()
    return [f for e in O.engines if isinstance(e, InteractionLoop)
            for f in e.lawDispatcher.functors if isinstance(f, Law2_ScGeom_MindlinPhys_Mindlin)]


def start(scenario: str) -> RunContext | None:
    """Build the run context; prints and returns None when the run is already complete."""
    try:
        return RunContext(scenario)
    except SkipRun as s:
        sys.stderr.write(f"[{scenario}] complete run file exists, skipped: {s}\n")
        return None


def run_scene(scenario: str, build):
    """Run a scenario's scene script: the run context (:func:`start`; nothing more when
    the run file is already complete), an empty YADE scene (``O.reset()``), then
    ``build(ctx)``, which builds the scene and runs its phases; errors as in
    :func:`main_guard`."""
    def main():
        ctx = start(scenario)
        if ctx is not None:
            yade.wrapper.Omega().reset()
            build(ctx)
    main_guard(main)


def main_guard(fn):
    """Run a scenario's main(): errors become one line on stderr and exit status 2."""
    try:
        fn()
    except RunCut as e:
        sys.stderr.write(f"[run cut] {e}\n")
    except (ValueError, BlowUp, io.RunFileError) as e:
        sys.stderr.write(f"error: {e}\n")
        sys.stderr.flush()
        os._exit(2)
    except Exception as e:  # unexpected: keep the traceback
        import traceback
        traceback.print_exc()
        sys.stderr.flush()
        os._exit(3)
    sys.stdout.flush()
    sys.stderr.flush()
