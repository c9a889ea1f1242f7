"""Parameters of seed 003 (003_7cf3d01582392779.txt): a square silo whose four walls
are each split into two panels that vibrate horizontally, normal to themselves.

Seed values (its section IV, simulations): box 0.1 × 0.1 × 0.5 m (W × D × H),
50 000 spheres, mean diameter 4.65 mm with a Gaussian spread of 0.465 mm, density
16 kg/m^3 (polystyrene), normal restitution 0.9, tangential restitution 0.33,
friction 0.3 (variants: restitution 0.7, friction 0.5; frictionless walls, its
Fig. 7), grain-wall = grain-grain collision parameters; vibration cases static,
20 Hz / 1.5 mm, 50 Hz / 2 and 3 mm; orifice opened at t = 15 s.

Our reading of "amplitude": the displacement amplitude A of x(t) = A sin(2π f t)
(the seed's wall-induced shear rate 4 v_wall / W with v_wall = 2π f A gives its
8 s^-1 at 20 Hz / 1.5 mm and 38 s^-1 at 50 Hz / 3 mm, which fixes this reading).

Contact law: linear spring-dashpot (YADE ViscElMat), see :meth:`contact_constants`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from silolib.constants import GRAVITY  # noqa: F401  (importable from here as before)

from .base import ScenarioParams, param

SOLID_FRACTION_ESTIMATE = 0.60   # random packing of 10 %-polydisperse spheres (sizing only)
MAX_AMPLITUDE_OVER_WIDTH = 0.05  # amplitude must stay below this fraction of the box width


@dataclass(frozen=True)
class VibratingSiloParams(ScenarioParams):
    scenario = "vibrating_silo"

    # --- silo (seed 003, section IV) ---------------------------------------------
    box_width_m: float = param(0.1, "m", "inner width = depth W of the square box", gt=0)
    box_height_m: float = param(0.5, "m", "height of the box (two panels of half this height per wall)", gt=0)
    panels_per_wall: int = param(2, "1", "panels stacked per wall (seed: 2, i.e. 8 panels)", ge=1, le=8)
    panel_overhang_m: float = param(0.006, "m", "each panel extends this far beyond the box edges (and the "
                                    "bottom plate beyond the walls) so no gap opens at corners", ge=0)
    orifice_diameter_m: float = param(0.035, "m", "diameter D of the circular orifice in the bottom centre", gt=0)
    # --- grains ---------------------------------------------------------------------
    n_grains: int = param(50000, "1", "number of spheres poured", ge=10)
    grain_diameter_m: float = param(4.65e-3, "m", "mean sphere diameter d", gt=0)
    grain_size_rel_std: float = param(0.10, "1", "relative std of the Gaussian diameters (truncated at 2 sigma)",
                                      ge=0, lt=0.5)
    grain_density_kg_m3: float = param(16.0, "kg/m^3", "sphere material density (polystyrene beads)", gt=0)
    restitution_normal: float = param(0.9, "1", "normal restitution (grain-grain and grain-wall)", gt=0, le=1)
    restitution_tangential: float = param(0.33, "1", "tangential restitution (YADE/Pournin convention)", gt=0, le=1)
    friction_grain: float = param(0.3, "1", "grain-grain Coulomb friction coefficient", ge=0)
    friction_wall: float = param(0.3, "1", "grain-wall Coulomb friction coefficient (0: frictionless walls)", ge=0)
    # --- vibration --------------------------------------------------------------------
    frequency_Hz: float = param(0.0, "Hz", "wall vibration frequency f (0: static walls)", ge=0, le=1000)
    amplitude_m: float = param(0.0, "m", "wall displacement amplitude A (x = A sin 2 pi f t)", ge=0)
    vibrate_during_fill: bool = param(False, "", "walls vibrate while pouring (seed's vibrating Janssen curve) "
                                      "instead of starting after the fill")
    # --- protocol ---------------------------------------------------------------------
    n_pour_increments: int = param(8, "1", "the grains are poured in this many equal batches", ge=1, le=100)
    pour_increment_time_s: float = param(0.6, "s", "simulated time given to each batch to fall and settle", gt=0)
    orifice_open_time_s: float = param(15.0, "s", "time the orifice opens (seed: 15 s)", gt=0)
    max_discharge_time_s: float = param(40.0, "s", "discharge stops after this time at the latest", gt=0)
    # --- contact stiffness and time step ---------------------------------------------------
    max_overlap_ratio: float = param(0.02, "1", "design overlap / mean diameter at the reference velocity", gt=0, lt=0.2)
    reference_velocity_m_s: float = param(1.0, "m/s", "impact speed used to size kn (>= fastest wall speed "
                                          "2 pi f A and pour impacts)", gt=0)
    timestep_fraction: float = param(0.2, "1", "time step / critical step sqrt(m_min/kn)", gt=0, le=1)
    seed: int = param(1, "", "random seed of sizes and filling", ge=0)

    def check_consistency(self):
        w = self.box_width_m
        if self.orifice_diameter_m >= w:
            raise ValueError(f"orifice_diameter_m: {self.orifice_diameter_m} m must be smaller than "
                             f"box_width_m {w} m")
        if self.amplitude_m >= MAX_AMPLITUDE_OVER_WIDTH * w:
            raise ValueError(f"amplitude_m: {self.amplitude_m} m must be below {MAX_AMPLITUDE_OVER_WIDTH:g} "
                             f"x box_width_m = {MAX_AMPLITUDE_OVER_WIDTH * w:g} m")
        if (self.frequency_Hz > 0) != (self.amplitude_m > 0):
            raise ValueError("amplitude_m: frequency_Hz and amplitude_m must both be zero (static walls) "
                             f"or both > 0, got f={self.frequency_Hz} Hz, A={self.amplitude_m} m")
        if self.amplitude_m > 0 and self.panel_overhang_m <= self.amplitude_m:
            raise ValueError(f"panel_overhang_m: {self.panel_overhang_m} m must exceed amplitude_m "
                             f"{self.amplitude_m} m or gaps open at the corners")
        dmax = self.grain_diameter_m * (1 + 2 * self.grain_size_rel_std)
        if dmax >= self.orifice_diameter_m:
            raise ValueError(f"orifice_diameter_m: {self.orifice_diameter_m} m does not pass the largest "
                             f"grain {dmax:.4g} m")
        if 8 * dmax > w:
            raise ValueError(f"grain_diameter_m: box_width_m {w} m is less than 8 largest grains ({dmax:.4g} m)")
        h = self.estimated_column_height_m()
        if h > 0.95 * self.box_height_m:
            raise ValueError(f"n_grains: {self.n_grains} grains make a column of about {h:.3g} m, more than "
                             f"95 % of box_height_m {self.box_height_m} m")
        if self.fill_time_s >= self.orifice_open_time_s:
            raise ValueError(f"orifice_open_time_s: {self.orifice_open_time_s} s must be later than the end of "
                             f"the fill (n_pour_increments x pour_increment_time_s = {self.fill_time_s:g} s)")
        v_wall = self.wall_speed_amplitude_m_s
        if v_wall > self.reference_velocity_m_s:
            raise ValueError(f"reference_velocity_m_s: {self.reference_velocity_m_s} m/s is below the wall "
                             f"speed 2 pi f A = {v_wall:.3g} m/s; the stiffness would be too low")

    # --- derived quantities ---------------------------------------------------------
    @property
    def fill_time_s(self) -> float:
        return self.n_pour_increments * self.pour_increment_time_s

    @property
    def vibrating(self) -> bool:
        return self.frequency_Hz > 0 and self.amplitude_m > 0

    @property
    def wall_speed_amplitude_m_s(self) -> float:
        """v_wall = 2 π f A [m/s]."""
        return 2 * math.pi * self.frequency_Hz * self.amplitude_m

    @property
    def wall_shear_rate_estimate_per_s(self) -> float:
        """Seed's estimate of the wall-induced shear rate 4 v_wall / W [1/s]."""
        return 4 * self.wall_speed_amplitude_m_s / self.box_width_m

    @property
    def mean_grain_mass_kg(self) -> float:
        return self.grain_density_kg_m3 * math.pi / 6 * self.grain_diameter_m ** 3 * (1 + 3 * self.grain_size_rel_std ** 2)

    def estimated_column_height_m(self) -> float:
        """Settled column height [m] at ``SOLID_FRACTION_ESTIMATE`` (sizing, not physics)."""
        v = self.n_grains * math.pi / 6 * self.grain_diameter_m ** 3 * (1 + 3 * self.grain_size_rel_std ** 2)
        return v / (SOLID_FRACTION_ESTIMATE * self.box_width_m ** 2)

    def contact_constants(self) -> dict:
        """Contact (pair) constants of the linear spring-dashpot, the same for grain-grain
        and grain-wall pairs (seed: "the same collision parameters were used").

        kn = m (v_ref / (δ d))²: a collision of reduced mass m at speed v_ref reaches the
        overlap δ d (δ = ``max_overlap_ratio``; linear spring: δ_max = v sqrt(m_eff/kn)),
        with m the mean grain mass (a grain on a wall; grain-grain pairs overlap less).
        cn from the normal restitution e_n for the grain-grain reduced mass m/2
        (cn = 2 ζ sqrt(m_eff kn), ζ = −ln e / sqrt(π² + ln² e)).  Tangential: YADE's
        ViscElMat en/et convention (Pournin et al. 2001): ks = (2/7) kn (π² + ln² e_t) /
        (π² + ln² e_n), cs = (2/7) · 2 ln(1/e_t) sqrt(m_eff kn) / sqrt(π² + ln² e_n).
        """
        m = self.mean_grain_mass_kg
        d = self.grain_diameter_m
        kn = m * (self.reference_velocity_m_s / (self.max_overlap_ratio * d)) ** 2
        ln_en, ln_et = math.log(self.restitution_normal), math.log(self.restitution_tangential)
        denom = math.pi ** 2 + ln_en ** 2

        def cn_for(m_eff):
            return -2.0 * ln_en * math.sqrt(m_eff * kn / denom)

        def cs_for(m_eff):
            return -(2.0 / 7.0) * 2.0 * ln_et * math.sqrt(m_eff * kn / denom)

        ks = (2.0 / 7.0) * kn * (math.pi ** 2 + ln_et ** 2) / denom
        return dict(kn=kn, ks=ks, cn_gg=cn_for(m / 2), cs_gg=cs_for(m / 2), cn_gw=cn_for(m), cs_gw=cs_for(m))

    def critical_timestep_s(self) -> float:
        """sqrt(m_min / kn) [s] with m_min the lightest grain (2 σ below the mean diameter)."""
        dmin = self.grain_diameter_m * (1 - 2 * self.grain_size_rel_std)
        m_min = self.grain_density_kg_m3 * math.pi / 6 * dmin ** 3
        return math.sqrt(m_min / self.contact_constants()["kn"])

    def timestep_s(self) -> float:
        return self.timestep_fraction * self.critical_timestep_s()


# Physics overrides per level (they change state_id) and run settings (they do not).
# smoke: 300 coarse grains, 2 batches, 0.2 s of vibration, 0.6 s of discharge (a test, no physics).
# quick: 2000 coarse grains (2x the seed's d, box/d = 10.8 instead of 21.5, column about
#        1.45 W instead of 4.5 W), a softer contact (5 % design overlap instead of 2 %),
#        5 batches of 0.25 s, 0.75 s of vibration before the orifice opens at 2 s instead
#        of 15 s (15 cycles at 20 Hz), discharge of at most 2 s.  See docs/vibrating_silo.md.
# full: the seed's numbers (50 000 grains of 4.65 mm, orifice opens at 15 s).
COARSE = dict(grain_diameter_m=9.3e-3, max_overlap_ratio=0.05, timestep_fraction=0.25)
LEVELS = {
    "smoke": dict(params=dict(COARSE, n_grains=300, n_pour_increments=2, pour_increment_time_s=0.25,
                              orifice_open_time_s=0.7, max_discharge_time_s=0.6, orifice_diameter_m=0.055),
                  run=dict(record_period_s=0.0047)),
    # time step 0.4 (not COARSE's 0.25) √(m_min/kn): 1.57x cheaper, max headline error against the
    # sweep's reference 4.6 % instead of 3.7 % (vibrating_silo.sweep.table, docs/vibrating_silo.md)
    "quick": dict(params=dict(COARSE, timestep_fraction=0.4, n_grains=2000, n_pour_increments=5,
                              pour_increment_time_s=0.25,
                              orifice_open_time_s=2.0, max_discharge_time_s=2.0, orifice_diameter_m=0.055),
                  run=dict(record_period_s=0.0047)),
    # reference: the settings that resolve the seed's Janssen column and Beverloo fit (tables
    # vibrating_silo.reference.table; docs/vibrating_silo.md): the quick contact and step, a
    # 4.5 W Janssen column of the coarse grains, and 5 orifices of 6.2 mm grains (4/3 of the
    # seed's) for Beverloo, with up to 6 s of discharge
    "reference": dict(params=dict(COARSE, timestep_fraction=0.4, pour_increment_time_s=0.25,
                                  max_discharge_time_s=6.0, orifice_diameter_m=0.055),
                      run=dict(record_period_s=0.0047)),
    "full": dict(params=dict(), run=dict(record_period_s=0.0047)),
}
