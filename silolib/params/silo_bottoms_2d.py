"""Parameters of seed 002's 2D silos (002_942428c55bea99f2.txt): flat, hopper and
double-opening bottoms.

Our reading of the seed (its Tables 1–2 and Section 3):

* silo 1.3 m high, 0.4 m wide; flat and "cylinder-hopper" bottoms have one 0.08 m
  outlet, the double-opening bottom two 0.04 m outlets; the hopper angles are 0°,
  45° and 45° for flat, hopper and double, so the double bottom is a "W": each half
  of the width is a 45° hopper onto its own centred 0.04 m outlet (outlets at
  x = 0.1 and 0.3 m, a ridge 0.08 m high in the middle).
* 3500 grains of **diameter** 6 mm and 4000 of diameter 7.5 mm (Table 1 says
  "particle diameter (mm) 6 and 7.5"); 7500 grains in all (the abstract's
  "10,000 soybeans" contradicts Table 1; we follow the table).
* contact constants of Table 2 are *contact* values (grain–grain and grain–wall).
  The normal damping "η_n (N/m)" has no consistent unit: read as N·s/m it is
  ζ ≈ 51 times critical for a 6 mm pair (restitution 0), and an explicit dashpot of
  that size needs Δt < 2 m_eff/c ≈ 9e-7 s, six times below the seed's own step —
  see :meth:`SiloBottoms2DParams.contact_damping` and
  :meth:`SiloBottoms2DParams.damped_critical_timestep_s`.  By default the dashpots are
  capped at critical damping (``max_damping_ratio`` = 1); a larger cap, up to the
  seed's literal value, is switched on after the bed has settled at critical damping.
* the double bottom's Fig. 1b is not dimensioned: ``double_shape`` = "hoppers" gives
  the "W" (``hopper_angle_double_deg`` 45°) or a flat plate with two slots (0°),
  "lambda_roof" a flat floor with two slots and a Λ roof between them
  (:func:`silolib.geometry.box.lambda_roof_bottom_profile`).

Discs are YADE spheres moving in the x–z plane (y translation and x, z rotations
blocked), with the mass and inertia of 3D spheres (m = ρ π d³/6).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..geometry.box import lambda_roof_bottom_profile, slot_bottom_profile
from .base import ScenarioParams, param

BOTTOMS = ("flat", "hopper", "double")
#: shapes of the double bottom: its two halves as hoppers (the "W"; at 0° a flat plate with
#: two slots) or a flat floor with two slots and a Λ roof between them
DOUBLE_SHAPES = ("hoppers", "lambda_roof")
#: the readings of seed 002's double bottom (Fig. 1b), as runs name them
DOUBLE_READINGS = ("w_hoppers", "flat_two_slots", "lambda_roof")
#: random packing fraction of a bidisperse disc assembly (area fraction; for fit checks)
AREA_FRACTION_ESTIMATE = 0.80
#: relative excess of a grain-wall constant over 2 x grain-grain accepted as rounding
WALL_RULE_TOLERANCE = 1e-4


def damped_single_contact_limit_s(m_eff: float, kn: float, cn: float) -> float:
    """Stability limit [s] of YADE's leapfrog for one linear spring-dashpot contact:
    Δt < (2/ω0)(sqrt(1 + ζ²) − ζ), ω0 = sqrt(kn/m_eff), ζ = cn / (2 sqrt(m_eff kn))
    (:meth:`SiloBottoms2DParams.damped_critical_timestep_s` derives it); 2/ω0 without
    damping, 2 m_eff/cn for ζ ≫ 1."""
    if not (m_eff > 0 and kn > 0 and cn >= 0):
        raise ValueError(f"m_eff, kn, cn: need m_eff > 0, kn > 0, cn >= 0, got {m_eff!r}, {kn!r}, {cn!r}")
    zeta = cn / (2.0 * math.sqrt(m_eff * kn))
    return 2.0 * math.sqrt(m_eff / kn) * (math.sqrt(1.0 + zeta * zeta) - zeta)


@dataclass(frozen=True)
class SiloBottoms2DParams(ScenarioParams):
    scenario = "silo_bottoms_2d"

    # --- silo (seed 002, Section 3) ----------------------------------------------
    bottom: str = param("flat", "", "bottom design", choices=BOTTOMS)
    silo_width_m: float = param(0.4, "m", "inner width w", gt=0)
    silo_height_m: float = param(1.3, "m", "height h above the outlet plane", gt=0)
    outlet_width_single_m: float = param(0.08, "m", "outlet width of the flat and hopper bottoms", gt=0)
    outlet_width_double_m: float = param(0.04, "m", "width of each of the two outlets of the double bottom", gt=0)
    hopper_angle_hopper_deg: float = param(45.0, "deg", "hopper wall angle from the horizontal (hopper bottom)", gt=0, lt=90)
    hopper_angle_double_deg: float = param(45.0, "deg", "wall angle of the double bottom's two hoppers (0 = flat plate with two slots)", ge=0, lt=90)
    double_shape: str = param("hoppers", "", "double bottom: 'hoppers' (each half a hopper onto its outlet at "
                              "hopper_angle_double_deg) or 'lambda_roof' (flat floor, two slots, a Λ roof between "
                              "them)", choices=DOUBLE_SHAPES, legacy_value="hoppers")
    roof_angle_deg: float = param(45.0, "deg", "Λ roof: angle of its two faces from the horizontal", gt=0, lt=90,
                                  legacy_value=45.0)
    roof_base_width_m: float = param(0.0, "m", "Λ roof: width of its base on the floor, centred between the outlets "
                                     "(0 = the whole floor between their inner edges)", ge=0, legacy_value=0.0)
    n_bottom_segments: int = param(10, "1", "bottom wall split into this many equal-length pressure segments", ge=2)
    # --- grains (Table 1) ------------------------------------------------------------
    n_small: int = param(3500, "1", "number of small discs", ge=0)
    diameter_small_m: float = param(0.006, "m", "small disc diameter", gt=0)
    n_large: int = param(4000, "1", "number of large discs", ge=0)
    diameter_large_m: float = param(0.0075, "m", "large disc diameter", gt=0)
    density_kg_m3: float = param(1033.0, "kg/m^3", "grain density (mass = ρ π d³/6, sphere)", gt=0)
    # --- contacts (Table 2, contact values) --------------------------------------------
    kn_grain_N_m: float = param(2.8322e4, "N/m", "normal stiffness grain-grain", gt=0)
    kn_wall_N_m: float = param(5.6645e4, "N/m", "normal stiffness grain-wall", gt=0)
    ks_grain_N_m: float = param(2.5740e4, "N/m", "tangential stiffness grain-grain", gt=0)
    ks_wall_N_m: float = param(4.5314e4, "N/m", "tangential stiffness grain-wall", gt=0)
    cn_grain_N_s_m: float = param(130.48, "N s/m", "seed's normal damping grain-grain (read as N s/m)", ge=0)
    cn_wall_N_s_m: float = param(139.62, "N s/m", "seed's normal damping grain-wall (read as N s/m)", ge=0)
    max_damping_ratio: float = param(1.0, "1", "cap of the contact damping ratio ζ at the lightest pair during the "
                                     "discharge (1 = critical; > 1 over-damped; a cap above the seed's literal "
                                     "η_n, ζ ≈ 51, gives the literal dashpots)", gt=0)
    settle_damping_ratio: float = param(1.0, "1", "cap of ζ while the bed settles: min(this, max_damping_ratio); "
                                        "when max_damping_ratio is larger, the dashpots of the materials and of "
                                        "every existing contact are raised to it at the end of settling",
                                        gt=0, legacy_value=1.0)
    discharge_timestep_fraction: float = param(0.5, "1", "after that switch: time step / damped critical step "
                                               "(damped_critical_timestep_s); the settling step is kept if smaller",
                                               gt=0, legacy_value=0.5)
    friction_grain: float = param(0.33, "1", "sliding friction grain-grain", ge=0)
    friction_wall: float = param(0.35, "1", "sliding friction grain-wall", ge=0)
    # --- numerics and filling ------------------------------------------------------------
    timestep_fraction: float = param(0.25, "1", "time step / critical step sqrt(m_min / kn_wall)", gt=0, le=1)
    timestep_s: float = param(0.0, "s", "explicit time step; 0 = use timestep_fraction (seed: 5.2711e-6)", ge=0)
    fill_damping: float = param(0.4, "1", "NewtonIntegrator damping while the bed settles (0 during discharge)", ge=0, lt=1)
    pressure_thickness_m: float = param(0.0075, "m", "thickness of the disc layer for pressure = force / (length × thickness)", gt=0)
    seed: int = param(1, "", "random seed of the size mix and the lattice jitter", ge=0)

    # --- derived geometry ------------------------------------------------------------------
    @property
    def n_outlets(self) -> int:
        return 2 if self.bottom == "double" else 1

    @property
    def outlet_width_m(self) -> float:
        return self.outlet_width_double_m if self.bottom == "double" else self.outlet_width_single_m

    @property
    def lambda_roof(self) -> bool:
        """True for the double bottom read as a flat floor with a Λ roof between its outlets."""
        return self.bottom == "double" and self.double_shape == "lambda_roof"

    @property
    def hopper_angle_deg(self) -> float:
        """Angle of the bottom walls that rise from the outlets to the side walls [deg]
        (0 for the flat floor of the Λ-roof reading; the roof's own angle is roof_angle_deg)."""
        if self.lambda_roof:
            return 0.0
        return {"flat": 0.0, "hopper": self.hopper_angle_hopper_deg,
                "double": self.hopper_angle_double_deg}[self.bottom]

    @property
    def hopper_height_m(self) -> float:
        """Height of the bottom at the side walls [m] (the hoppers' top; 0 for the Λ roof)."""
        cell = self.silo_width_m / self.n_outlets
        return 0.5 * (cell - self.outlet_width_m) * math.tan(math.radians(self.hopper_angle_deg))

    @property
    def roof_gap_m(self) -> float:
        """Floor between the inner edges of the two outlets [m] (where a Λ roof can stand)."""
        return 0.5 * self.silo_width_m - self.outlet_width_double_m

    @property
    def roof_base_m(self) -> float:
        """Base width of the Λ roof used [m] (``roof_base_width_m``, 0 = the whole gap)."""
        return self.roof_base_width_m if self.roof_base_width_m > 0 else self.roof_gap_m

    @property
    def roof_height_m(self) -> float:
        """Apex height of the Λ roof [m] (0 when the bottom has none)."""
        if not self.lambda_roof:
            return 0.0
        return 0.5 * self.roof_base_m * math.tan(math.radians(self.roof_angle_deg))

    @property
    def double_bottom_reading(self):
        """Which reading of seed 002's double bottom this is (:data:`DOUBLE_READINGS`),
        None for the flat and hopper bottoms."""
        if self.bottom != "double":
            return None
        if self.double_shape == "lambda_roof":
            return "lambda_roof"
        return "flat_two_slots" if self.hopper_angle_double_deg == 0 else "w_hoppers"

    def bottom_profile(self):
        """``(polylines, gaps, top_height)`` of the bottom in the x–z plane (as
        :func:`silolib.geometry.box.slot_bottom_profile`)."""
        if self.lambda_roof:
            return lambda_roof_bottom_profile(self.silo_width_m, self.outlet_width_m, self.roof_base_m,
                                              self.roof_angle_deg)
        return slot_bottom_profile(self.silo_width_m, self.outlet_width_m, self.hopper_angle_deg, self.n_outlets)

    def outlet_centres_m(self) -> list:
        cell = self.silo_width_m / self.n_outlets
        return [(j + 0.5) * cell for j in range(self.n_outlets)]

    def silo_area_m2(self) -> float:
        """Cross-section [m^2] of the silo above its bottom, below ``silo_height_m``."""
        if self.lambda_roof:
            return self.silo_width_m * self.silo_height_m - 0.5 * self.roof_base_m * self.roof_height_m
        cell = self.silo_width_m / self.n_outlets
        dead = self.n_outlets * 0.5 * (cell - self.outlet_width_m) * self.hopper_height_m
        return self.silo_width_m * self.silo_height_m - dead

    @property
    def n_grains(self) -> int:
        return self.n_small + self.n_large

    def grain_area_m2(self) -> float:
        """Sum of the disc areas π d²/4 [m^2]."""
        return math.pi / 4 * (self.n_small * self.diameter_small_m ** 2
                              + self.n_large * self.diameter_large_m ** 2)

    def bed_area_m2(self) -> float:
        """Area [m^2] the bed needs at ``AREA_FRACTION_ESTIMATE``."""
        return self.grain_area_m2() / AREA_FRACTION_ESTIMATE

    def grain_masses_kg(self) -> tuple:
        """(small, large) sphere masses ρ π d³/6 [kg]."""
        f = self.density_kg_m3 * math.pi / 6
        return f * self.diameter_small_m ** 3, f * self.diameter_large_m ** 3

    def d_min(self) -> float:
        ds = [d for d, n in ((self.diameter_small_m, self.n_small), (self.diameter_large_m, self.n_large)) if n > 0]
        return min(ds)

    def d_max(self) -> float:
        ds = [d for d, n in ((self.diameter_small_m, self.n_small), (self.diameter_large_m, self.n_large)) if n > 0]
        return max(ds)

    # --- contacts and time steps ------------------------------------------------------------
    def critical_timestep_s(self) -> float:
        """sqrt(m_min / kn_max) [s]: lightest grain on the stiffest (wall) spring."""
        m_min = self.density_kg_m3 * math.pi / 6 * self.d_min() ** 3
        return math.sqrt(m_min / max(self.kn_grain_N_m, self.kn_wall_N_m))

    def timestep(self) -> float:
        """The step of the settling (and of the whole run without a damping switch) [s]:
        ``timestep_s`` if given, else the fraction of the critical step."""
        return self.timestep_s if self.timestep_s > 0 else self.timestep_fraction * self.critical_timestep_s()

    def _lightest_mass_kg(self) -> float:
        return self.grain_masses_kg()[0] if self.n_small > 0 else self.grain_masses_kg()[1]

    def contact_damping(self, cap: float | None = None) -> dict:
        """Contact dashpots used [N s/m] at the damping-ratio cap ``cap`` (default
        ``max_damping_ratio``) and what they imply.

        The seed's η_n, read as N·s/m, is ζ = c / (2 sqrt(m_eff kn)) ≈ 51 for two
        6 mm grains: restitution 0 and an explicit-integration limit
        Δt < 2 m_eff / c ≈ 9e-7 s.  The dashpot used is c = min(η_n, cap · 2 sqrt(m_eff kn))
        with m_eff of the lightest pair (two small grains; a small grain on a wall for
        grain–wall); a cap above the seed's ζ gives its literal values.  The grain–wall
        value is also at most 2 × the grain–grain one (``cn_wall_used``: the most a
        rigid wall in series with the grain can give, :func:`silolib.materials.series_material_constants`).
        With cap ≤ 1 the wall value is exactly twice the grain one, as for the seed's
        stiffnesses.  ``zeta_grain`` and ``zeta_wall`` are the damping ratios of the
        dashpots used at the lightest pairs.
        """
        cap = self.max_damping_ratio if cap is None else cap
        m_s = self._lightest_mass_kg()
        c_gg_crit = 2.0 * math.sqrt(0.5 * m_s * self.kn_grain_N_m)
        c_gw_crit = 2.0 * math.sqrt(m_s * self.kn_wall_N_m)
        c_gg = min(self.cn_grain_N_s_m, cap * c_gg_crit)
        c_gw = min(self.cn_wall_N_s_m, cap * c_gw_crit)
        c_gw_used = min(c_gw, 2.0 * c_gg)
        return dict(cn_grain=c_gg, cn_wall=c_gw, cn_wall_used=c_gw_used,
                    zeta_seed_grain=self.cn_grain_N_s_m / c_gg_crit,
                    zeta_seed_wall=self.cn_wall_N_s_m / c_gw_crit,
                    zeta_grain=c_gg / c_gg_crit, zeta_wall=c_gw_used / c_gw_crit,
                    cn_grain_critical=c_gg_crit, cn_wall_critical=c_gw_crit)

    def damped_critical_timestep_s(self, cap: float | None = None) -> float:
        """Critical step [s] of the damped contacts at the damping-ratio cap ``cap``
        (default ``max_damping_ratio``).

        YADE's NewtonIntegrator is a leapfrog: v(t+Δt/2) = v(t−Δt/2) + Δt F(t)/m,
        x(t+Δt) = x(t) + Δt v(t+Δt/2), and Law2_ScGeom_ViscElPhys_Basic evaluates the
        dashpot with the stored velocity v(t−Δt/2).  For one linear spring-dashpot
        (ω0² = kn/m_eff, ζ = cn / (2 sqrt(m_eff kn))) this gives
        x_{n+1} = (2 − 2ζΩ − Ω²) x_n − (1 − 2ζΩ) x_{n−1} with Ω = ω0 Δt, stable (Jury)
        for Ω < 2 (sqrt(1 + ζ²) − ζ) — the single-contact limit
        Δt < (2/ω0)(sqrt(1 + ζ²) − ζ), which is 2 m_eff/cn for ζ ≫ 1 (checked in YADE:
        tests/test_silo_bottoms_2d.py).  As for the undamped critical step
        (:meth:`critical_timestep_s`, half of the single-contact limit 2/ω0), half of it
        is returned, Δt_c(ζ) = (1/ω0)(sqrt(1 + ζ²) − ζ), the smallest over the two pair
        types (lightest grains); a settled 2D bed switched to ζ = 10 or 51 stayed at rest
        at 0.8 Δt_c(ζ) and heated at 1.2 Δt_c(ζ) (docs/silo_bottoms_2d.md, "Damping").
        """
        d = self.contact_damping(cap)
        m_s = self._lightest_mass_kg()
        # ζ of each pair from its dashpot and critical dashpot (as contact_damping states them)
        pairs = ((0.5 * m_s, self.kn_grain_N_m, d["zeta_grain"]), (m_s, self.kn_wall_N_m, d["zeta_wall"]))
        return min(0.5 * damped_single_contact_limit_s(m_eff, kn, 2.0 * zeta * math.sqrt(m_eff * kn))
                   for m_eff, kn, zeta in pairs)

    @property
    def settle_damping_cap(self) -> float:
        """ζ cap while the bed settles: min(settle_damping_ratio, max_damping_ratio)."""
        return min(self.settle_damping_ratio, self.max_damping_ratio)

    @property
    def damping_switch(self) -> bool:
        """True when the dashpots are raised at the end of settling (the discharge's cap
        exceeds the settling's)."""
        return self.max_damping_ratio > self.settle_damping_cap

    def discharge_timestep(self) -> float:
        """The step from the end of settling on [s]: without a damping switch the settling
        step; with one, min(settling step, discharge_timestep_fraction × Δt_c(ζ))."""
        if not self.damping_switch:
            return self.timestep()
        return min(self.timestep(), self.discharge_timestep_fraction * self.damped_critical_timestep_s())

    def wall_contact_stiffness(self) -> tuple:
        """(kn, ks) grain–wall contact values [N/m] used: the seed's, clipped to
        2 × grain–grain (the most a wall in series with the grain can give)."""
        return (min(self.kn_wall_N_m, 2 * self.kn_grain_N_m),
                min(self.ks_wall_N_m, 2 * self.ks_grain_N_m))

    # --- validation ------------------------------------------------------------------------
    def _check_double_shape(self):
        default = {f: type(self).__dataclass_fields__[f].default
                   for f in ("hopper_angle_double_deg", "roof_angle_deg", "roof_base_width_m")}
        if self.double_shape == "lambda_roof":
            if self.bottom != "double":
                raise ValueError(f"double_shape: 'lambda_roof' is a reading of the double bottom; bottom is "
                                 f"{self.bottom!r}")
            if self.hopper_angle_double_deg != default["hopper_angle_double_deg"]:
                raise ValueError("hopper_angle_double_deg: not used by the Λ roof (its faces' angle is "
                                 "roof_angle_deg); leave it at its default")
            gap = self.roof_gap_m
            base = self.roof_base_m
            if base >= self.silo_width_m:
                raise ValueError(f"roof_base_width_m: a Λ roof {base} m wide leaves the silo "
                                 f"(silo_width_m {self.silo_width_m} m)")
            if base > gap * (1 + 1e-12):
                raise ValueError(f"roof_base_width_m: a Λ roof {base} m wide closes an outlet: the floor between "
                                 f"the two outlets is {gap:.4g} m (silo_width_m / 2 − outlet_width_double_m)")
            if self.roof_height_m >= self.silo_height_m:
                raise ValueError(f"roof_angle_deg: the Λ roof's apex ({self.roof_height_m:.4g} m at "
                                 f"{self.roof_angle_deg}°) leaves the silo (silo_height_m {self.silo_height_m} m)")
        else:
            for name in ("roof_angle_deg", "roof_base_width_m"):
                if getattr(self, name) != default[name]:
                    raise ValueError(f"{name}: only used with double_shape='lambda_roof'; leave it at its default")

    def _check_timesteps(self):
        settle_crit = self.damped_critical_timestep_s(self.settle_damping_cap)
        if self.timestep() >= settle_crit:
            name = "timestep_s" if self.timestep_s > 0 else "timestep_fraction"
            zeta = self.contact_damping(self.settle_damping_cap)["zeta_grain"]
            raise ValueError(f"{name}: the time step {self.timestep():.4g} s is not below the damped critical step "
                             f"{settle_crit:.4g} s of the contacts the bed settles with (ζ = {zeta:.3g}; "
                             f"Δt_c(ζ) = sqrt(m_eff/kn) (sqrt(1 + ζ²) − ζ)): use timestep_fraction < "
                             f"{settle_crit / self.critical_timestep_s():.4g}, or settle_damping_ratio")
        if self.damping_switch and self.discharge_timestep_fraction >= 1.0:
            crit = self.damped_critical_timestep_s()
            raise ValueError(f"discharge_timestep_fraction: {self.discharge_timestep_fraction} puts the step "
                             f"{self.discharge_timestep_fraction * crit:.4g} s at or above the damped critical step "
                             f"{crit:.4g} s (ζ = {self.contact_damping()['zeta_grain']:.3g}); it must be < 1")

    def check_consistency(self):
        if self.n_grains < 1:
            raise ValueError("n_small: n_small + n_large must be >= 1")
        self._check_double_shape()
        cell = self.silo_width_m / self.n_outlets
        if self.outlet_width_m >= cell:
            name = "outlet_width_double_m" if self.bottom == "double" else "outlet_width_single_m"
            raise ValueError(f"{name}: outlet {self.outlet_width_m} m must be smaller than the "
                             f"width per outlet {cell} m (silo_width_m {self.silo_width_m} m)")
        if self.d_max() >= self.outlet_width_m:
            raise ValueError(f"diameter_large_m: largest grain {self.d_max()} m does not pass the "
                             f"outlet ({self.outlet_width_m} m)")
        if self.hopper_height_m >= self.silo_height_m:
            raise ValueError(f"silo_height_m: {self.silo_height_m} m must exceed the hopper height "
                             f"{self.hopper_height_m:.4g} m")
        if self.bed_area_m2() > self.silo_area_m2():
            raise ValueError(f"n_large: {self.n_grains} grains need about {self.bed_area_m2():.4g} m^2 "
                             f"(area fraction {AREA_FRACTION_ESTIMATE}) but the silo holds "
                             f"{self.silo_area_m2():.4g} m^2")
        # the seed's 5.6645e4 is 2 × 2.8322e4 to its rounding (1.8e-5 above); up to
        # WALL_RULE_TOLERANCE above 2 × grain is accepted and clipped (wall_contact_kn)
        if self.kn_wall_N_m > 2 * self.kn_grain_N_m * (1 + WALL_RULE_TOLERANCE):
            raise ValueError("kn_wall_N_m: must not exceed 2 × kn_grain_N_m (series rule, rigid wall)")
        if self.ks_wall_N_m > 2 * self.ks_grain_N_m * (1 + WALL_RULE_TOLERANCE):
            raise ValueError("ks_wall_N_m: must not exceed 2 × ks_grain_N_m (series rule, rigid wall)")
        if self.timestep() >= self.critical_timestep_s():
            raise ValueError(f"timestep_s: {self.timestep():.4g} s is not below the critical step "
                             f"{self.critical_timestep_s():.4g} s")
        self._check_timesteps()


# Physics overrides per level (they change state_id) and run lengths (they do not).
# quick: grain count and discharge window from benchmarks/silo_bottoms_2d_quick_error.py.
# reference: the seed's 7500 discs at the quick level's physics (critical damping, the damping
# study decides whether the seed's literal dashpot replaces it), discharged until empty, jammed or
# 9 s, to see arches at the seed's 0.04 m outlets form and break or bound their rate per passage
# (docs/silo_bottoms_2d.md "Reference level": ~1000 CPU s per simulated second of the full bed).
# mass_fractions: the discharged fractions at which the bottoms are compared (equal mass).
# pressure_window_s: bottom pressures are compared as means over the first this many
# seconds of discharge (seed 002 Fig. 9: the first 70 s), the same window for every bottom.
LEVELS = {
    "smoke": dict(params=dict(n_small=140, n_large=160),
                  run=dict(settle_time_s=0.35, discharge_time_s=0.25, arch_window_s=0.1, pressure_window_s=0.1,
                           n_snapshots=3, record_period_s=0.02, mass_fractions=(0.1, 0.2, 0.3, 0.4))),
    "quick": dict(params=dict(n_small=1167, n_large=1333),
                  run=dict(settle_time_s=0.7, discharge_time_s=1.0, arch_window_s=0.3, pressure_window_s=0.5,
                           n_snapshots=4, record_period_s=0.02, mass_fractions=(0.1, 0.2, 0.3, 0.4))),
    "reference": dict(params=dict(),
                      run=dict(settle_time_s=1.5, discharge_time_s=9.0, arch_window_s=1.0, pressure_window_s=2.0,
                               stop_after_no_flow_s=5.0, n_snapshots=8, record_period_s=0.02,
                               mass_fractions=(0.1, 0.2, 0.3, 0.4))),
    "full": dict(params=dict(),
                 run=dict(settle_time_s=1.5, discharge_time_s=100.0, arch_window_s=1.0, pressure_window_s=70.0,
                          stop_after_no_flow_s=10.0, n_snapshots=8, record_period_s=0.05,
                          mass_fractions=(0.1, 0.2, 0.3, 0.4))),
}
