"""The standard samplers of the recorder, one constructor each.

Each returns a :class:`Sampler`, the ``(fn, units, long_name)`` triple that
``RunContext.add_samplers({name: ...})`` takes (``fn()`` also gives the value now); ``long_name`` (stored with the series)
can be given to say what the scene's grains are ("clumps", "discs").  The callables are
read every ``record_period_s`` of simulated time.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
import yade

from . import engines


class Sampler(NamedTuple):
    fn: Callable        # () -> float or array, read at every record
    units: str
    long_name: str


def _omega():
    return yade.wrapper.Omega()


def kinetic_energy(long_name: str = "total kinetic energy"):
    """Total kinetic energy [J] of the scene (YADE's ``utils.kineticEnergy``)."""
    return Sampler((lambda: yade.utils.kineticEnergy()), "J", long_name)


def max_overlap_ratio(long_name: str = "largest overlap / radius"):
    """Largest overlap / radius of the sphere-sphere contacts (YADE's
    ``utils.maxOverlapRatio``; 0 without any contact)."""
    def sample():
        return yade.utils.maxOverlapRatio() if len(_omega().interactions) else 0.0
    return Sampler(sample, "1", long_name)


def discharged_mass(outflow, long_name: str = "mass of grains that left through the outlet"):
    """Mass [kg] of the grains the outflow has logged as discharged."""
    return Sampler((lambda: outflow.mass), "kg", long_name)


def group_force(ids, long_name: str):
    """Sum of the contact forces (x, y, z) [N] on the bodies ``ids`` (the facets of a
    wall group, a panel)."""
    return Sampler((lambda: engines.group_force(ids)), "N", long_name)


def grains_in_silo(outflow, long_name: str = "number of grains above the outlet plane"):
    """Number of the outflow's grains whose centre is above its outlet plane ``z_outlet``."""
    def sample():
        bodies, z0, n = _omega().bodies, outflow.z_outlet, 0
        for i in outflow.grain_ids:
            b = bodies[i]
            if b is not None and b.state.pos[2] > z0:
                n += 1
        return n
    return Sampler(sample, "1", long_name)


def mass_in_silo(outflow, long_name: str = "mass of the grains above the outlet plane"):
    """Mass [kg] of the outflow's grains whose centre is above its outlet plane
    ``z_outlet``, summed in the order of their body ids."""
    def sample():
        bodies, z0, m = _omega().bodies, outflow.z_outlet, []
        for i in sorted(outflow.grain_ids):
            b = bodies[i]
            if b is not None and b.state.pos[2] > z0:
                m.append(b.state.mass)
        return float(np.array(m, float).sum())
    return Sampler(sample, "kg", long_name)
