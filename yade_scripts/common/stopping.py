"""When a phase ends: the one stop rule of every discharge, and "at rest".

A discharge ends when the silo is emptied (a fraction of the bed mass has left), when
it is blocked (no grain has left for a window of simulated time), or when the bed is at
rest (kinetic energy per grain below a bound, looked at only once no grain has left for
a shorter window).  A scene declares which of the three apply, with their parameters,
and gives ``rule.until`` to the run loop::

    rule = StopRule(outflow, bed_mass_kg=bed_mass, emptied_fraction=0.995, blocked_window_s=2.0)
    ctx.run_phase("discharge", duration_s=..., until=rule.until, min_duration_s=0.05)
    rule.reason      # "emptied", "blocked", the at-rest name, or None (ended by duration)

The run loop calls ``until`` every hook period once the phase's ``min_duration_s`` has
passed (``RunContext.tick``, after the outflow scan and the recorder).  Settling phases
use :class:`AtRest` alone: ``until=AtRest(ke_per_grain_J, n_grains)``.

YADE is read only through :func:`_sim_time` and :func:`_kinetic_energy` (imported when
called), so the rule itself is plain Python, tested without YADE (tests/test_stopping.py).
"""
from __future__ import annotations

import math


def _sim_time() -> float:
    """Simulated time [s] of the running scene."""
    import yade
    return yade.wrapper.Omega().time


def _kinetic_energy() -> float:
    """Total kinetic energy [J] of the scene."""
    import yade
    return yade.utils.kineticEnergy()


def _check_positive(name, value):
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


class AtRest:
    """The bed is at rest when the total kinetic energy [J] is below
    ``ke_per_grain_J`` × the number of grains.

    ``n_grains``: the count, fixed (a settling phase: the grains created); None inside a
    :class:`StopRule`, which passes the number of grains its outflow still tracks at each
    check.  ``after_no_exit_s`` [s] (StopRule only): look only once no grain has left for
    this long (a flowing bed is not at rest, and the kinetic energy is not summed every
    hook period).  ``name()``: what the rest is called when the rule stops on it (e.g.
    "jammed" when arches hold every outlet); default "at rest".
    ``kinetic_energy_J`` is the value of the last check.
    """

    def __init__(self, ke_per_grain_J: float, n_grains: int | None = None, *, after_no_exit_s: float = 0.0,
                 name=None):
        _check_positive("ke_per_grain_J", ke_per_grain_J)
        if n_grains is not None and not (isinstance(n_grains, int) and n_grains >= 0):
            raise ValueError(f"n_grains: must be an integer >= 0, got {n_grains!r}")
        if not (math.isfinite(after_no_exit_s) and after_no_exit_s >= 0):
            raise ValueError(f"after_no_exit_s: must be finite and >= 0 s, got {after_no_exit_s!r}")
        self.ke_per_grain_J = ke_per_grain_J
        self.n_grains = n_grains
        self.after_no_exit_s = float(after_no_exit_s)
        self.name = name
        self.kinetic_energy_J = math.nan

    def check(self, n_grains: int) -> bool:
        ke = _kinetic_energy()
        self.kinetic_energy_J = float(ke)
        return ke < self.ke_per_grain_J * n_grains

    def __call__(self) -> bool:
        """The phase condition of a settling phase (fixed ``n_grains``)."""
        if self.n_grains is None:
            raise ValueError("n_grains: AtRest used as a phase condition needs the grain count")
        return self.check(self.n_grains)


class StopRule:
    """The end of a discharge, checked in this order at each call of :meth:`until`:

    1. **emptied**: the discharged mass (``outflow.mass``) ≥ ``emptied_fraction`` ×
       ``bed_mass_kg``.  At ``emptied_fraction`` = 1 the test is "no tracked grain is
       left" (counted, not summed: the exit masses summed in another order than the bed
       mass can miss it by rounding).
    2. **blocked**: no grain has left for more than ``blocked_window_s`` [s].
    3. **at rest** (:class:`AtRest`, optional): no grain has left for more than
       ``at_rest.after_no_exit_s`` and the kinetic energy is below its bound for the
       grains still tracked; the reason is ``at_rest.name()`` when given.

    A criterion given as None does not apply (at least one must).  "A grain has left" is
    a new entry in the outflow's exit log.  Create the rule when the outlet opens: the
    windows count from the simulated time of its creation.  After the phase, ``reason``
    says which criterion stopped it (None: the phase ended by its duration or a test's
    step cap), ``stop_time_s`` when, and ``kinetic_energy_J`` the kinetic energy when
    it stopped at rest (NaN otherwise).
    """

    def __init__(self, outflow, *, bed_mass_kg: float | None = None, emptied_fraction: float | None = None,
                 blocked_window_s: float | None = None, at_rest: AtRest | None = None):
        if emptied_fraction is None and blocked_window_s is None and at_rest is None:
            raise ValueError("StopRule: give at least one of emptied_fraction, blocked_window_s, at_rest")
        if emptied_fraction is not None:
            if not (0.0 < emptied_fraction <= 1.0):
                raise ValueError(f"emptied_fraction: must be in (0, 1], got {emptied_fraction!r}")
            if emptied_fraction < 1.0:
                _check_positive("bed_mass_kg", bed_mass_kg)
        if blocked_window_s is not None:
            _check_positive("blocked_window_s", blocked_window_s)
        self.outflow = outflow
        self.bed_mass_kg = bed_mass_kg
        self.emptied_fraction = emptied_fraction
        self.blocked_window_s = blocked_window_s
        self.at_rest = at_rest
        self.last_exit_time_s = _sim_time()   # the outlet opened: no exit yet
        self._n_seen = outflow.count
        self.reason = None
        self.stop_time_s = math.nan
        self.kinetic_energy_J = math.nan

    def _stop(self, reason: str) -> bool:
        self.reason = reason
        self.stop_time_s = _sim_time()
        return True

    def until(self) -> bool:
        """True when the discharge is over (and ``reason`` set)."""
        now = _sim_time()
        out = self.outflow
        if out.count > self._n_seen:
            self._n_seen = out.count
            self.last_exit_time_s = now
        f = self.emptied_fraction
        if f is not None and (not out.grain_ids if f == 1.0 else out.mass >= f * self.bed_mass_kg):
            return self._stop("emptied")
        quiet = now - self.last_exit_time_s
        if self.blocked_window_s is not None and quiet > self.blocked_window_s:
            return self._stop("blocked")
        rest = self.at_rest
        if rest is not None and quiet > rest.after_no_exit_s and rest.check(len(out.grain_ids)):
            self.kinetic_energy_J = rest.kinetic_energy_J
            return self._stop(rest.name() if rest.name is not None else "at rest")
        return False
