"""Central pouring into a cylindrical silo (seed 001, §3.3: filled through the central
orifice; with the tube, into the tube): the inlet column on the axis, the speed the
grains enter it with, the random placement of rigid clumps in it, and the largest
overlap a pour's impact can make (the blow-up guard's bound).

Plain Python/numpy (no YADE), SI units: lengths [m], speeds [m/s], masses [kg].
"""
from __future__ import annotations

import math

import numpy as np

from silolib.constants import GRAVITY
from silolib.geometry.cylinder import _check_positive, _check_sector, in_sector
from silolib.particles import random_rotations


def free_fall_speed(drop_height: float, gravity: float = GRAVITY) -> float:
    """Speed [m/s] after a free fall from rest over ``drop_height`` [m]: sqrt(2 g h)."""
    if not (math.isfinite(drop_height) and drop_height >= 0):
        raise ValueError(f"drop_height: must be finite and >= 0 m, got {drop_height!r}")
    if not (math.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity: must be finite and > 0 m/s^2, got {gravity!r}")
    return math.sqrt(2.0 * gravity * drop_height)


def inlet_column_height(speed: float, period: float, clump_size: float, gravity: float = GRAVITY) -> float:
    """Height [m] of the inlet column refilled every ``period`` [s]: the distance the
    previous batch, entering at ``speed`` [m/s], has fallen in one period
    (v T + g T²/2), plus one ``clump_size`` [m] so that consecutive batches leave no
    gap in the stream."""
    _check_positive(period=period, clump_size=clump_size)
    if not (math.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed: must be finite and >= 0 m/s, got {speed!r}")
    return speed * period + 0.5 * gravity * period * period + clump_size


def place_clumps_in_column(n: int, radius: float, z_lo: float, z_hi: float, member_offsets,
                           member_radius: float, rng: np.random.Generator, *, obstacles=None,
                           gap: float = 0.0, attempts_per_clump: int = 40, sector_deg: float = 360.0):
    """Random sequential placement of up to ``n`` rigid clumps in the vertical column
    r ≤ ``radius``, ``z_lo`` ≤ z ≤ ``z_hi`` [m] on the axis (a pour inlet).

    Each clump is its ``member_offsets`` (k, 3) [m] (relative to its centre) turned by
    a uniformly random rotation; a candidate (centre uniform in the column, random
    rotation) is accepted when every member sphere (radius ``member_radius``) lies
    wholly inside the column and is at least ``gap`` [m] clear of every member of the
    clumps accepted before and of every ``obstacles`` sphere ((M, 4): x, y, z, r — e.g.
    the grains of the previous batch still in the column).  Gives up after
    ``attempts_per_clump`` · n candidates, so it returns fewer than ``n`` clumps when the
    column is full.  With ``sector_deg`` < 360 the column is its sector 0 ≤ θ ≤ S and
    every member sphere is also ``gap`` clear of the two mirror planes.

    Returns ``(centres (m, 3), rotations (m, 3, 3), members (m, k, 3))``, m ≤ n, with
    members = centre + R · offset.
    """
    off = np.asarray(member_offsets, float).reshape(-1, 3)
    _check_positive(radius=radius, member_radius=member_radius)
    if not (isinstance(n, (int, np.integer)) and n >= 0):
        raise ValueError(f"n: must be an integer >= 0, got {n!r}")
    if not z_hi > z_lo:
        raise ValueError(f"z_hi: {z_hi} m must exceed z_lo {z_lo} m")
    if gap < 0:
        raise ValueError(f"gap: must be >= 0 m, got {gap!r}")
    b = float(np.max(np.linalg.norm(off, axis=1))) + member_radius      # bounding radius
    if radius < b or z_hi - z_lo < 2 * member_radius:
        raise ValueError(f"radius: the inlet column (radius {radius:.4g} m, height {z_hi - z_lo:.4g} m) "
                         f"cannot hold one clump of bounding radius {b:.4g} m")
    obs = np.zeros((0, 4)) if obstacles is None else np.asarray(obstacles, float).reshape(-1, 4)
    # obstacles that can touch the column at all
    near = (np.hypot(obs[:, 0], obs[:, 1]) - obs[:, 3] < radius + gap) & \
           (obs[:, 2] + obs[:, 3] > z_lo - gap) & (obs[:, 2] - obs[:, 3] < z_hi + gap)
    obs = obs[near]
    k = off.shape[0]
    n_try = int(attempts_per_clump) * max(int(n), 1)
    # all candidates at once: centre uniform in the column, uniformly random rotation
    r_c = max(radius - member_radius, 0.0)     # centres beyond this cannot hold a member inside
    rr = r_c * np.sqrt(rng.random(n_try))
    _check_sector(sector_deg)
    th = 2 * np.pi * rng.random(n_try) if sector_deg == 360.0 else math.radians(sector_deg) * rng.random(n_try)
    cz = z_lo + member_radius + (z_hi - z_lo - 2 * member_radius) * rng.random(n_try)
    cen = np.c_[rr * np.cos(th), rr * np.sin(th), cz]
    rot = random_rotations(n_try, rng)
    mem = cen[:, None, :] + np.einsum("nij,kj->nki", rot, off)           # (n_try, k, 3)
    ok = np.all(np.hypot(mem[..., 0], mem[..., 1]) + member_radius <= radius, axis=1) & \
        np.all(mem[..., 2] - member_radius >= z_lo, axis=1) & np.all(mem[..., 2] + member_radius <= z_hi, axis=1)
    if sector_deg != 360.0:
        ok &= in_sector(mem.reshape(-1, 3), sector_deg, member_radius + gap).reshape(n_try, k).all(axis=1)
    for j in np.nonzero(ok)[0] if len(obs) else []:
        d = np.linalg.norm(mem[j][:, None, :] - obs[None, :, :3], axis=2)
        ok[j] = not np.any(d < member_radius + obs[None, :, 3] + gap)
    # sequential acceptance against the clumps accepted so far in this call
    acc = []
    lim = 2 * member_radius + gap
    for j in np.nonzero(ok)[0]:
        if len(acc) >= n:
            break
        if acc:
            A = mem[acc].reshape(-1, 3)
            if np.any(np.linalg.norm(mem[j][:, None, :] - A[None, :, :], axis=2) < lim):
                continue
        acc.append(j)
    acc = np.array(acc, int)
    return cen[acc].reshape(-1, 3), rot[acc].reshape(-1, 3, 3), mem[acc].reshape(-1, k, 3)


def hertz_impact_overlap(speed: float, effective_mass: float, effective_radius: float,
                         effective_young: float) -> float:
    """Largest overlap [m] of an undamped Hertz impact at ``speed`` [m/s]:
    δ = (15 m* v² / (16 E* √R*))^(2/5) (force F = 4/3 E* √R* δ^(3/2)); damping makes the
    real overlap smaller, so this bounds the overlap a pour's impacts produce."""
    _check_positive(effective_mass=effective_mass, effective_radius=effective_radius,
                    effective_young=effective_young)
    if not (math.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed: must be finite and >= 0 m/s, got {speed!r}")
    return (15.0 * effective_mass * speed * speed / (16.0 * effective_young * math.sqrt(effective_radius))) ** 0.4
