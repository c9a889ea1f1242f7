"""Material conversions, each with its formula and reference.

All functions take and return SI units.
"""
from __future__ import annotations

import math

import numpy as np


def shear_modulus(young_Pa: float, poisson: float) -> float:
    """G = E / (2 (1 + ν)) [Pa]."""
    _check_poisson(poisson)
    return young_Pa / (2.0 * (1.0 + poisson))


def young_modulus(shear_Pa: float, poisson: float) -> float:
    """E = 2 G (1 + ν) [Pa]."""
    _check_poisson(poisson)
    return 2.0 * shear_Pa * (1.0 + poisson)


def _check_poisson(nu):
    if not (-1.0 < nu < 0.5):
        raise ValueError(f"poisson: must be in (-1, 0.5), got {nu!r}")


def _check_restitution(e):
    if not (0.0 < e <= 1.0):
        raise ValueError(f"restitution: must be in (0, 1], got {e!r}")


def damping_ratio_from_restitution(e: float) -> float:
    """Damping ratio ζ of a linear spring-dashpot giving normal restitution e.

    ζ = −ln e / sqrt(π² + ln² e)   (e.g. Antypov & Elliott 2011; Luding 2008).
    """
    _check_restitution(e)
    le = math.log(e)
    return -le / math.sqrt(math.pi ** 2 + le ** 2)


def restitution_from_damping(cn: float, kn: float, m_eff: float) -> float:
    """Restitution of a linear spring-dashpot with dashpot cn [N s/m], spring kn [N/m]
    and reduced mass m_eff [kg]: e = exp(−ζ π / sqrt(1 − ζ²)), ζ = cn / (2 sqrt(m_eff kn)).

    Returns 0.0 for an over-damped contact (ζ ≥ 1).
    """
    zeta = cn / (2.0 * math.sqrt(m_eff * kn))
    if zeta >= 1.0:
        return 0.0
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def dashpot_from_restitution(e: float, kn: float, m_eff: float) -> float:
    """cn = 2 ζ sqrt(m_eff kn) [N s/m] with ζ from :func:`damping_ratio_from_restitution`."""
    return 2.0 * damping_ratio_from_restitution(e) * math.sqrt(m_eff * kn)


def linear_contact_duration(kn: float, m_eff: float, e: float = 1.0) -> float:
    """Duration [s] of a linear spring-dashpot collision: t_c = π / sqrt(kn/m − (cn/2m)²)."""
    zeta = damping_ratio_from_restitution(e)
    return math.pi / (math.sqrt(kn / m_eff) * math.sqrt(1.0 - zeta * zeta))


def linear_critical_timestep(m_min: float, kn_max: float) -> float:
    """Critical time step [s] of a linear contact network: Δt_c = sqrt(m_min / kn_max).

    The single undamped spring is stable for Δt < 2 sqrt(m_eff/k); a grain held by
    several contacts has a stiffer effective spring, so the conventional DEM bound
    Δt_c = sqrt(m/k) (O'Sullivan & Bray 2004, Eng. Comput. 21) is used and runs take a
    stated fraction of it.
    """
    if not (m_min > 0 and kn_max > 0):
        raise ValueError("linear_critical_timestep: m_min and kn_max must be > 0")
    return math.sqrt(m_min / kn_max)


def rayleigh_timestep(radius_m: float, density: float, shear_Pa: float, poisson: float) -> float:
    """Rayleigh critical time step [s] of a Hertzian contact (Li et al. 2005):
    Δt_R = π r sqrt(ρ/G) / (0.1631 ν + 0.8766)."""
    _check_poisson(poisson)
    return math.pi * radius_m * math.sqrt(density / shear_Pa) / (0.1631 * poisson + 0.8766)


def rumpf_bridge_force(cohesion_Pa: float, diameter_m: float, porosity: float,
                       coordination: float | None = None) -> float:
    """Liquid-bridge force [N] that gives a bulk tensile strength (cohesion) c.

    Rumpf (1958): σ_t = (1 − ε)/ε · F / d² for an assembly of equal spheres of
    diameter d and porosity ε (coordination k ε ≈ π assumed; the general form is
    σ_t = (1 − ε) k F / (π d²)).  Inverted: F = c d² ε / (1 − ε); with an explicit
    coordination number k: F = π c d² / ((1 − ε) k).
    """
    if not (0.0 < porosity < 1.0):
        raise ValueError(f"porosity: must be in (0, 1), got {porosity!r}")
    if cohesion_Pa < 0 or not math.isfinite(cohesion_Pa):
        raise ValueError(f"cohesion_Pa: must be finite and >= 0, got {cohesion_Pa!r}")
    if coordination is None:
        return cohesion_Pa * diameter_m ** 2 * porosity / (1.0 - porosity)
    return math.pi * cohesion_Pa * diameter_m ** 2 / ((1.0 - porosity) * coordination)


def rumpf_cohesion(bridge_force_N: float, diameter_m: float, porosity: float) -> float:
    """Inverse of :func:`rumpf_bridge_force` (k ε ≈ π): c = F (1 − ε) / (ε d²) [Pa]."""
    if not (0.0 < porosity < 1.0):
        raise ValueError(f"porosity: must be in (0, 1), got {porosity!r}")
    return bridge_force_N * (1.0 - porosity) / (porosity * diameter_m ** 2)


def capillary_peak_force(radius_m: float, surface_tension: float, contact_angle_deg: float) -> float:
    """Peak force [N] of a pendular bridge between equal spheres in contact:
    F = 2 π R γ cos θ (Willett et al. 2000, the zero-separation limit)."""
    return 2.0 * math.pi * radius_m * surface_tension * math.cos(math.radians(contact_angle_deg))


def surface_tension_for_force(force_N: float, radius_m: float, contact_angle_deg: float) -> float:
    """Surface tension [N/m] such that 2 π R γ cos θ = F (inverse of :func:`capillary_peak_force`)."""
    return force_N / (2.0 * math.pi * radius_m * math.cos(math.radians(contact_angle_deg)))


def bulk_density(particle_density: float, solid_fraction: float) -> float:
    """ρ_B = φ ρ_p [kg/m^3]."""
    return particle_density * solid_fraction


def hertz_mindlin_normal_stiffness_at(overlap_m: float, radius_eff_m: float, young_eff_Pa: float) -> float:
    """Tangent normal stiffness of a Hertz contact, dF/dδ = 2 E* sqrt(R* δ) [N/m]."""
    return 2.0 * young_eff_Pa * math.sqrt(radius_eff_m * overlap_m)


def effective_young(E1, nu1, E2=None, nu2=None) -> float:
    """E* = 1 / ((1 − ν1²)/E1 + (1 − ν2²)/E2) [Pa] (same material if E2 is None)."""
    if E2 is None:
        E2, nu2 = E1, nu1
    return 1.0 / ((1 - nu1 ** 2) / E1 + (1 - nu2 ** 2) / E2)


RIGID_WALL_FACTOR = 1.0e6  # a "rigid" wall material is this many times stiffer than the grain's
RIGID_TOLERANCE = 1.0e-4   # relative rounding of "grain-wall = 2 x grain-grain" still read as a rigid wall


def series_material_constants(grain_grain: float, grain_wall: float) -> tuple[float, float]:
    """Material constants (grain, wall) that give the wanted *contact* constants when
    the contact value is the series combination k = k1 k2 / (k1 + k2) (YADE's ViscEl
    Ip2 for kn, ks, cn, cs).

    k_grain = 2 k_gg;  k_wall = k_grain k_gw / (k_grain − k_gw).  A grain–wall value
    equal to 2 k_gg (a rigid wall in series with the grain, as in seed 002) has no
    finite solution: the wall gets ``RIGID_WALL_FACTOR`` × k_grain, which reproduces
    k_gw to a relative 1/RIGID_WALL_FACTOR; values within ``RIGID_TOLERANCE`` of 2 k_gg
    count as that case (seed 002 prints 5.6645e4 for 2 × 2.8322e4 = 5.6644e4).
    k_gw beyond that is impossible and refused.
    """
    if grain_grain <= 0 or grain_wall <= 0:
        raise ValueError("series_material_constants: contact constants must be > 0")
    kg = 2.0 * grain_grain
    if grain_wall > kg * (1 + RIGID_TOLERANCE):
        raise ValueError(f"grain_wall: {grain_wall:g} exceeds twice the grain-grain value "
                         f"{grain_grain:g}; no wall material can give it in series")
    if grain_wall >= kg * (1 - RIGID_TOLERANCE):
        return kg, RIGID_WALL_FACTOR * kg
    return kg, kg * grain_wall / (kg - grain_wall)


VISCEL_CONSTANTS = ("kn", "ks", "cn", "cs")   # YADE ViscElMat: [N/m], [N/m], [N s/m], [N s/m]


def viscel_material_constants(grain_grain: dict, grain_wall: dict) -> tuple[dict, dict]:
    """ViscElMat constants (grain, wall) that give the wanted contact constants.

    ``grain_grain`` and ``grain_wall`` hold the contact values kn [N/m], ks [N/m],
    cn [N s/m] and, when there is tangential damping, cs [N s/m] of the grain-grain and
    grain-wall contacts; each name is turned into the two materials' values by
    :func:`series_material_constants`.  A cs given on neither side is 0 on both
    materials (no tangential damping); given on one side, it is needed on the other.
    """
    damped = "cs" in grain_grain or "cs" in grain_wall
    names = VISCEL_CONSTANTS if damped else VISCEL_CONSTANTS[:3]
    for side, pair in (("grain_grain", grain_grain), ("grain_wall", grain_wall)):
        unknown = set(pair) - set(VISCEL_CONSTANTS)
        missing = set(names) - set(pair)
        if unknown or missing:
            raise ValueError(f"{side}: expected kn, ks, cn (and cs) contact constants; "
                             f"unknown {sorted(unknown)}, missing {sorted(missing)}")
    grain, wall = {}, {}
    for name in names:
        grain[name], wall[name] = series_material_constants(grain_grain[name], grain_wall[name])
    if not damped:
        grain["cs"] = wall["cs"] = 0.0
    return grain, wall


def linear_contact_constants(young_Pa: float, diameter_m: float, tangential_stiffness_ratio: float,
                             restitution_grain: float, restitution_wall: float,
                             mean_grain_mass_kg: float) -> tuple[dict, dict]:
    """Contact constants (grain–grain, grain–wall) of a linear spring–dashpot scene whose
    stiffness is set by a modulus: kn = E d / 2 [N/m] (= E r), ks = ratio × kn; the
    normal dashpots give the restitutions at the mean grain mass (reduced mass m/2 for
    two grains, m for a grain on a fixed wall, :func:`dashpot_from_restitution`).  The
    grain–wall dashpot is capped at twice the grain–grain one, the most a wall material
    can add in series (:func:`series_material_constants`).  Returns two dicts of kn, ks,
    cn for :func:`viscel_material_constants`."""
    for name, v in (("young_Pa", young_Pa), ("diameter_m", diameter_m), ("mean_grain_mass_kg", mean_grain_mass_kg),
                    ("tangential_stiffness_ratio", tangential_stiffness_ratio)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
    kn = young_Pa * diameter_m / 2.0
    ks = tangential_stiffness_ratio * kn
    cn_gg = dashpot_from_restitution(restitution_grain, kn, mean_grain_mass_kg / 2)
    cn_gw = dashpot_from_restitution(restitution_wall, kn, mean_grain_mass_kg)
    return dict(kn=kn, ks=ks, cn=cn_gg), dict(kn=kn, ks=ks, cn=min(cn_gw, 2 * cn_gg))


def rumpf_surface_tension(cohesion_Pa: float, diameter_m: float, porosity: float,
                          contact_angle_deg: float) -> tuple[float, float]:
    """(bridge force [N], surface tension [N/m]) that give a bulk cohesion c [Pa] by
    Rumpf's relation (:func:`rumpf_bridge_force`, k ε ≈ π) and the zero-gap force of a
    pendular bridge between equal spheres of radius d/2 (:func:`surface_tension_for_force`):
    γ = c d² ε / ((1 − ε) · 2π (d/2) cos θ)."""
    force = rumpf_bridge_force(cohesion_Pa, diameter_m, porosity)
    return force, surface_tension_for_force(force, diameter_m / 2, contact_angle_deg)
