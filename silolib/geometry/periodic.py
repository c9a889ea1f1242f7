"""A periodic cell for virtual material tests (plain numpy): a random loose cloud of
spheres in a cube with periodic boundaries, and the stress servo of the cell.

Coordinates: the cell is [0, L)³; positions are wrapped; distances use the minimum
image.  Lengths in metres, stresses in pascals (compression positive here: the
servo takes the compressive normal stress −σ_ii of a tension-positive tensor).
"""
from __future__ import annotations

import math

import numpy as np


def periodic_cell_size(diameters, solid_fraction: float) -> float:
    """Side L [m] of the cube that holds spheres of ``diameters`` [m] at ``solid_fraction``."""
    d = np.asarray(diameters, float)
    if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("diameters: need at least one finite diameter > 0 m")
    if not (0.0 < solid_fraction < 0.74):
        raise ValueError(f"solid_fraction: must be in (0, 0.74), got {solid_fraction!r}")
    return float((np.sum(math.pi / 6 * d ** 3) / solid_fraction) ** (1.0 / 3.0))


def periodic_random_cloud(diameters, cell_size: float, seed: int, max_tries: int = 2000) -> np.ndarray:
    """Centres [m] of non-overlapping spheres of ``diameters`` in the periodic cube of
    side ``cell_size``, by random sequential addition (largest first; each sphere tries
    up to ``max_tries`` uniform positions, seeded by ``seed``).  Returned in the order
    of ``diameters``.  ValueError naming ``cell_size`` when a sphere finds no place (the
    cloud is too dense for random addition: keep the solid fraction below ~0.35)."""
    d = np.asarray(diameters, float)
    L = float(cell_size)
    if not (math.isfinite(L) and L > 0):
        raise ValueError(f"cell_size: must be finite and > 0 m, got {cell_size!r}")
    if d.max() >= L:
        raise ValueError(f"cell_size: {L:.4g} m is not larger than the largest sphere {d.max():.4g} m")
    rng = np.random.default_rng(seed)
    order = np.argsort(-d, kind="stable")
    placed = np.zeros((0, 3))
    placed_r = np.zeros(0)
    out = np.zeros((d.size, 3))
    for i in order:
        r = 0.5 * d[i]
        for _ in range(int(max_tries)):
            x = rng.uniform(0.0, L, 3)
            if placed.size:
                delta = placed - x
                delta -= L * np.round(delta / L)
                if np.any(np.einsum("ij,ij->i", delta, delta) < (placed_r + r) ** 2):
                    continue
            break
        else:
            raise ValueError(f"cell_size: no place for sphere {i} (d = {d[i]:.4g} m) after {max_tries} tries in a "
                             f"{L:.4g} m cell; the cloud is too dense for random addition")
        placed = np.vstack([placed, x])
        placed_r = np.append(placed_r, r)
        out[i] = x
    return out


def min_image_gaps(centres, radii, cell_size: float) -> np.ndarray:
    """Surface gaps [m] of every pair (i < j) of spheres in the periodic cube (minimum
    image; negative = overlap), as a condensed vector."""
    c = np.asarray(centres, float)
    r = np.asarray(radii, float)
    L = float(cell_size)
    i, j = np.triu_indices(len(c), 1)
    delta = c[j] - c[i]
    delta -= L * np.round(delta / L)
    return np.linalg.norm(delta, axis=1) - (r[i] + r[j])


def servo_strain_rate(compressive_stress_Pa: float, target_Pa: float, stiffness_Pa: float, tick_s: float,
                      max_rate_per_s: float, loop: float = 0.3) -> float:
    """Strain rate [1/s] of a cell axis that drives its compressive normal stress σ to
    the target: the strain that would remove the stress error at the estimated
    stiffness E, (target − σ)/E, taken at the fraction ``loop`` per servo tick of
    ``tick_s`` seconds, with the sign of a compression (negative rate while σ is below
    the target), capped at ±``max_rate_per_s``:

        rate = −clip(loop (target − σ) / (E tick), −max, max)

    A proportional servo on an elastic response is stable for ``loop`` < 2 if E is the
    true stiffness; E = kn/d over-estimates a packing's, so 0.3 leaves a margin."""
    for name, v in (("target_Pa", target_Pa), ("stiffness_Pa", stiffness_Pa), ("tick_s", tick_s),
                    ("max_rate_per_s", max_rate_per_s), ("loop", loop)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
    rate = loop * (target_Pa - float(compressive_stress_Pa)) / (stiffness_Pa * tick_s)
    return -max(-max_rate_per_s, min(max_rate_per_s, rate))


class StressServo:
    """Proportional–integral servo of one cell axis on its compressive normal stress.

    The proportional part is :func:`servo_strain_rate` (``loop`` of the estimated strain
    error per tick at the stiffness E); a sheared packing flows, so its tangent
    stiffness is far below E and a proportional servo alone leaves a steady error
    (the stress droops while the bed dilates).  The integral part removes it: the
    accumulated relative error, turned into a rate with the proportional gain over
    ``integral_ticks`` ticks, supplies the compression the flow needs.  The integral is
    clamped so that it alone never exceeds ``max_rate_per_s`` (no wind-up).
    """

    def __init__(self, target_Pa: float, max_rate_per_s: float, loop: float = 0.3, integral_ticks: float = 50.0):
        for name, v in (("target_Pa", target_Pa), ("max_rate_per_s", max_rate_per_s), ("loop", loop),
                        ("integral_ticks", integral_ticks)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
        self.target = float(target_Pa)
        self.max_rate = float(max_rate_per_s)
        self.loop = float(loop)
        self.integral_ticks = float(integral_ticks)
        self.integral = 0.0           # Σ relative error × tick [s]

    def rate(self, compressive_stress_Pa: float, stiffness_Pa: float, tick_s: float) -> float:
        """Strain rate [1/s] for this tick (negative = compress)."""
        err = (self.target - float(compressive_stress_Pa)) / self.target
        kp = self.loop * self.target / (stiffness_Pa * tick_s)          # [1/s] per unit relative error
        ki = kp / (self.integral_ticks * tick_s)                        # [1/s²]
        self.integral += err * tick_s
        lim = self.max_rate / ki
        self.integral = max(-lim, min(lim, self.integral))
        r = kp * err + ki * self.integral
        return -max(-self.max_rate, min(self.max_rate, r))
