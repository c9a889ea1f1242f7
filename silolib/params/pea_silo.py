"""Parameters of seed 000's pea silo (000_32ebc6312f2774a6.txt, Blaszczyk, Kotela &
Leszczynski, "Application of the fractional oscillator equation to simulations of
granular flow in a silo").

Geometry (its Fig. 1, our reading): a flat container of width H4 = 0.073 m whose
vertical section (height H3 = 0.299 m) sits on a symmetric wedge hopper of height
H2 − H3 = 0.100 m converging to a slot outlet H1 = 0.0425 m wide; total height
H2 = 0.399 m.  Where the bed height of Fig. 2 is counted from is not stated: from the
outlet plane (``bed_datum = "outlet_plane"``, the default) or from the top of the hopper
(``"hopper_top"``: a bed 0.1 m taller).  How the outlet was opened is not stated either:
a lid erased at once (``gate = "instant"``) or a gate sliding across the slot
(``"sliding"`` at ``gate_speed_m_s``).  The depth of the flat container is not given:
it is our choice (``silo_depth_m``, see docs/pea_silo.md for the measured sensitivity
of T_d to it).

Grain and contact values: the paper gives none.  Size, density and pea–steel friction
are measured properties of dry peas (Yalcin, Ozarslan & Akbas 2007, J. Food Eng.
79:731–735); the seed modulus range is from the Institute of Agrophysics PAS (Lublin);
no published DEM input set, restitution or pea–pea friction for peas was found (each
docstring says which values are our choice).  No parameter is calibrated: no single
coefficient in a physical range (wall or grain friction, rolling damping, restitution,
depth, grain shape) brings the dry T_d to 0.88 s in this geometry (measured,
docs/pea_silo.md); dry and wet runs share every value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .base import ScenarioParams, param

CAPILLARY_MODELS = ("Willett_numeric", "Willett_analytic", "Weigert", "Rabinovich",
                    "Lambert", "Soulie")
#: where ``bed_height_m`` is counted from (seed 000, Fig. 2 does not say)
BED_DATUMS = ("outlet_plane", "hopper_top")
#: how the outlet opens: the lid erased at once, or a gate sliding across the slot (+x)
GATES = ("instant", "sliding")
DEFAULT_GATE_SPEED_M_S = 0.3      # a hand-pulled slide gate: 0.2-0.5 m/s (our estimate)
SOLID_FRACTION_ESTIMATE = 0.60   # random loose packing of near-monodisperse spheres (for fit checks)


@dataclass(frozen=True)
class PeaSiloParams(ScenarioParams):
    scenario = "pea_silo"

    # --- silo (seed 000, Fig. 1) --------------------------------------------------
    outlet_width_m: float = param(0.0425, "m", "slot outlet width H1", gt=0)
    silo_height_m: float = param(0.399, "m", "total height H2 (outlet plane to top)", gt=0)
    vertical_section_height_m: float = param(0.299, "m", "height H3 of the vertical-walled part", gt=0)
    silo_width_m: float = param(0.073, "m", "inner width H4", gt=0)
    silo_depth_m: float = param(0.016, "m", "inner depth of the flat container (our choice, ≈ 2.1 mean "
                                "diameters: quasi-2D; T_d 6 % / 11 % above the 4 d / 6 d boxes, half the "
                                "grains of 4 d; see docs/pea_silo.md)", gt=0)
    bed_height_m: float = param(0.21, "m", "initial bed height (dry 0.21, wet 0.23, Fig. 2) above the datum "
                                "bed_datum", gt=0)
    bed_datum: str = param("outlet_plane", "", "where bed_height_m is counted from: 'outlet_plane' (z = 0) or "
                           "'hopper_top' (z = H2 - H3, the bed is then 0.1 m taller); Fig. 2 does not say",
                           choices=BED_DATUMS, legacy_value="outlet_plane")
    # --- the gate (seed 000 does not say how the outlet was opened) ----------------
    gate: str = param("instant", "", "'instant': the outlet lid is erased at t = 0; 'sliding': the lid slides "
                      "across the slot (+x) at gate_speed_m_s and is erased once clear of it",
                      choices=GATES, legacy_value="instant")
    gate_speed_m_s: float = param(DEFAULT_GATE_SPEED_M_S, "m/s", "speed of the sliding gate (a hand-pulled "
                                  "slide: 0.2-0.5 m/s, our estimate); only with gate = 'sliding'", gt=0,
                                  legacy_value=DEFAULT_GATE_SPEED_M_S)
    # --- peas ----------------------------------------------------------------------
    grain_diameter_m: float = param(0.00664, "m", "mean pea diameter: volume-equivalent sphere of a dry pea, from "
                                    "the 1000-seed mass 177.7 g and true density 1160.5 kg/m^3 of Yalcin, Ozarslan & "
                                    "Akbas (2007, J. Food Eng. 79:731, cv. Bolero at 10 % d.b.; axes 7.80 x 6.41 x "
                                    "5.55 mm, sphericity 0.84)", gt=0)
    grain_size_rel_std: float = param(0.05, "1", "relative std of the truncated-Gaussian diameter (our choice: "
                                      "no spread published)", ge=0, lt=0.5)
    grain_density_kg_m3: float = param(1160.0, "kg/m^3", "pea true density, dry (Yalcin et al. 2007: 1160.5 at "
                                       "10 % d.b.; bulk 712 kg/m^3)", gt=0)
    young_modulus_Pa: float = param(1.0e7, "Pa", "modulus setting the linear contact stiffness kn = E d/2; reduced "
                                    "from the pea seeds' 100-400 MPa (Institute of Agrophysics PAS, 'Mechanical properties of granular "
                                    "agro-materials', Part I, p. 46) for the time step; "
                                    "x0.3 and x3 studied in docs/pea_silo.md", gt=0)
    tangential_stiffness_ratio: float = param(0.8, "1", "ks/kn", gt=0, le=1.0)
    friction_grain: float = param(0.3, "1", "grain-grain sliding friction (no pea-pea value found; inside the "
                                  "0.19-0.58 static friction of five seed species incl. pea, Kaliniewicz et al. "
                                  "2015, Technical Sciences 18:85; T_d insensitive, docs/pea_silo.md)", ge=0)
    friction_wall: float = param(0.3, "1", "grain-wall sliding friction: pea on stainless steel 0.27-0.31 "
                                 "(Yalcin et al. 2007; no pea-perspex value found); not calibrated: T_d saturates "
                                 "near 0.55 s at 0.8, see docs/pea_silo.md", ge=0)
    restitution_grain: float = param(0.5, "1", "grain-grain normal restitution (no published pea value found: our "
                                     "choice; 0.1 gives the same T_d within 0.2 %, docs/pea_silo.md)", gt=0, le=1)
    restitution_wall: float = param(0.5, "1", "grain-wall normal restitution (no published pea value found: our "
                                    "choice)", gt=0, le=1)
    rolling_damping_m_s: float = param(0.0, "m s", "viscous rolling resistance: torque -c_r |F_n| (w_1 - w_2) on "
                                       "every contact (YADE 2023.02a ViscElMat.mR with mRtype=1, which is viscous, "
                                       "not Coulomb: measured, tests/test_pea_silo.py); same on grains and walls",
                                       ge=0)
    # --- capillary cohesion (wet peas) --------------------------------------------
    cohesion_over_cmax: float = param(0.0, "1", "c / c_max (0 = dry)", ge=0)
    cohesion_max_Pa: float = param(10600.0, "Pa", "c_max of seed 000 (wet peas)", gt=0)
    capillary_model: str = param("Willett_analytic", "", "ViscElCap bridge model (Willett_analytic: closed form "
                                 "whose zero-gap force is exactly 2 pi R gamma cos(theta), so the Rumpf force maps "
                                 "to gamma without a fit)", choices=CAPILLARY_MODELS)
    contact_angle_deg: float = param(20.0, "deg", "liquid contact angle (YADE's ViscElCapMat.theta is in degrees)", ge=0, lt=90)
    bridge_volume_rel: float = param(1e-3, "1", "liquid bridge volume / grain volume (sets the rupture distance, "
                                     "Willett's s_c ~ 0.19 R at 1e-3)", gt=0, lt=0.1)
    bridge_surface_tension_N_per_m: float = param(0.0, "N/m", "surface tension of the bridges: 0 = from c/c_max "
                                                  "by Rumpf's relation (the first reading); > 0 = this value (the "
                                                  "bulk-cohesion calibration of pea_cohesion_test)", ge=0,
                                                  legacy_value=0.0)
    front_back_bridges: bool = param(True, "", "wet runs: liquid bridges between grains and the front/back walls; "
                                     "False = those walls are dry (a material choice bracketing the thin-box "
                                     "artefact: at 2.4 d depth nearly every grain touches one)", legacy_value=True)
    # --- numerics -----------------------------------------------------------------
    timestep_fraction: float = param(0.2, "1", "time step / critical step sqrt(m_min/kn)", gt=0, le=1)
    seed: int = param(1, "", "random seed of sizes and filling", ge=0)

    @property
    def hopper_height_m(self) -> float:
        return self.silo_height_m - self.vertical_section_height_m

    @property
    def bed_top_m(self) -> float:
        """Height [m] of the bed's top above the outlet plane (``bed_height_m`` from its datum)."""
        return self.bed_height_m + (self.hopper_height_m if self.bed_datum == "hopper_top" else 0.0)

    @property
    def gate_travel_time_s(self) -> float:
        """Time [s] the sliding gate takes to clear the slot (outlet width / speed); 0 for 'instant'."""
        return self.outlet_width_m / self.gate_speed_m_s if self.gate == "sliding" else 0.0

    @property
    def hopper_half_angle_deg(self) -> float:
        """Hopper wall angle from the vertical [deg] (Rose–Tanaka's θ)."""
        return 90.0 - self.hopper_angle_deg

    @property
    def hopper_angle_deg(self) -> float:
        """Hopper wall angle from the horizontal [deg]."""
        run = 0.5 * (self.silo_width_m - self.outlet_width_m)
        return math.degrees(math.atan2(self.hopper_height_m, run))

    def check_consistency(self):
        if self.outlet_width_m >= self.silo_width_m:
            raise ValueError(f"outlet_width_m: {self.outlet_width_m} m must be smaller than "
                             f"silo_width_m {self.silo_width_m} m")
        if self.vertical_section_height_m >= self.silo_height_m:
            raise ValueError("vertical_section_height_m: must be smaller than silo_height_m")
        if self.bed_top_m >= self.silo_height_m:
            raise ValueError(f"bed_height_m: {self.bed_height_m} m above the {self.bed_datum} "
                             f"({self.bed_top_m:.4g} m above the outlet) does not fit in the silo "
                             f"(silo_height_m {self.silo_height_m} m)")
        if self.bed_top_m <= self.hopper_height_m:
            raise ValueError(f"bed_height_m: must exceed the hopper height {self.hopper_height_m:.4g} m")
        if self.gate == "instant" and self.gate_speed_m_s != DEFAULT_GATE_SPEED_M_S:
            raise ValueError(f"gate_speed_m_s: {self.gate_speed_m_s} m/s is only used with gate = 'sliding' "
                             f"(gate is 'instant'); leave it at {DEFAULT_GATE_SPEED_M_S}")
        if self.cohesion_over_cmax <= 0 and not self.front_back_bridges:
            raise ValueError("front_back_bridges: False only applies to wet runs (cohesion_over_cmax > 0)")
        if self.cohesion_over_cmax <= 0 and self.bridge_surface_tension_N_per_m > 0:
            raise ValueError("bridge_surface_tension_N_per_m: only applies to wet runs (cohesion_over_cmax > 0)")
        dmax = self.grain_diameter_m * (1 + 2 * self.grain_size_rel_std)
        if dmax >= self.outlet_width_m:
            raise ValueError(f"grain_diameter_m: largest grain {dmax:.4g} m does not pass the outlet "
                             f"(outlet_width_m {self.outlet_width_m} m)")
        if self.silo_depth_m < dmax:
            raise ValueError(f"silo_depth_m: {self.silo_depth_m} m is thinner than the largest grain {dmax:.4g} m")

    # --- derived quantities --------------------------------------------------------
    def bed_cross_section_m2(self, height_m: float | None = None) -> float:
        """Area [m^2] of the silo's x–z cross-section below ``height_m`` above the outlet
        plane (default: the bed's top, :attr:`bed_top_m`)."""
        h = self.bed_top_m if height_m is None else height_m
        hh = self.hopper_height_m
        w, d = self.silo_width_m, self.outlet_width_m
        if h <= hh:
            top = d + (w - d) * h / hh
            return 0.5 * (d + top) * h
        return 0.5 * (d + w) * hh + (h - hh) * w

    def estimated_grain_count(self) -> int:
        """Grains in the bed at ``SOLID_FRACTION_ESTIMATE`` (sizing, not physics)."""
        v = self.bed_cross_section_m2() * self.silo_depth_m * SOLID_FRACTION_ESTIMATE
        return int(round(v / (math.pi / 6 * self.grain_diameter_m ** 3)))


def check_run_options(run: dict) -> dict:
    """Refuse run options that cannot describe a discharge: a blocked window that is
    not shorter than the run's cap (no run could ever be called blocked), non-positive
    durations.  Returns ``run``; ValueError naming the option."""
    for name in ("settle_time_s", "max_discharge_time_s", "blocked_window_s"):
        v = run.get(name)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0 s, got {v!r}")
    if run["blocked_window_s"] >= run["max_discharge_time_s"]:
        raise ValueError(f"blocked_window_s: {run['blocked_window_s']} s is not shorter than the run "
                         f"(max_discharge_time_s {run['max_discharge_time_s']} s): a window longer than the "
                         f"run can never see a blockade")
    return run


# Physics overrides per level (they change state_id) and run lengths (they do not).
# blocked_window_s: no grain out for this long with grains left = blocked.
# max_discharge_time_s caps the discharge (wet runs that still flow are "truncated").
LEVELS = {
    "smoke": dict(params=dict(bed_height_m=0.15, timestep_fraction=0.3),
                  run=dict(settle_time_s=0.3, max_discharge_time_s=1.0, blocked_window_s=0.3)),
    # quick: the cheapest settings within 5 % of the reference for dry AND wet runs
    # (docs/pea_silo.md): time-step fraction 0.4 (2x cheaper than the full level).  E x 0.3
    # is within 5 % dry but makes wet runs empty 18 % faster, so E stays 1e7 Pa.
    # Its 0.5 s window and 6 s cap are shorter than the paper's 25-31 s wet emptying: the
    # quick rows on blockade and wet emptying say "not resolved at this level".
    "quick": dict(params=dict(timestep_fraction=0.4),
                  run=dict(settle_time_s=0.4, max_discharge_time_s=6.0, blocked_window_s=0.5)),
    # reference: the quick physics (step fraction 0.4 is within 2.1 % of 0.2, dry and wet) with
    # the run rules of issue 17: blockade only after 2 s without a grain leaving, a 40 s cap
    # (the paper's wet runs last 25-31 s), h(t) sampled every 5 ms (the free surface of a 0.46 s
    # dry discharge on ~90 samples).  Its table holds every reading of the dry case and the
    # capillary sweep (yade_scripts/tables/pea_silo.reference.table, docs/pea_silo.md).
    "reference": dict(params=dict(timestep_fraction=0.4),
                      run=dict(settle_time_s=0.4, max_discharge_time_s=40.0, blocked_window_s=2.0,
                               record_period_s=0.005)),
    "full": dict(params=dict(),
                 run=dict(settle_time_s=0.6, max_discharge_time_s=40.0, blocked_window_s=2.0)),
}
for _level, _spec in LEVELS.items():      # every level's run rules can describe a discharge
    check_run_options(_spec["run"])
