"""Parameters of the virtual material test of the wet pea packing (issue 17, beyond seed
000): a periodic cell of the pea silo's grains with the pea silo's contact law (linear
spring–dashpot, ViscElCap liquid bridges of the given surface tension), compacted to a
normal stress and sheared at constant normal stress (simple shear); the Mohr–Coulomb
intercept c of the sheared strength over several normal stresses is the bulk cohesion
of the DEM material, measured as a function of the bridges' surface tension.  That
curve c(γ) replaces Rumpf's relation (``pea_silo.bridge_surface_tension_N_per_m``).

Grain and contact values are those of :class:`silolib.params.pea_silo.PeaSiloParams`
(their defaults, one source): a change there moves this test with it.  The walls of
the silo play no part (a periodic cell has none): c is the bulk's, not the walls'.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .base import ScenarioParams, param
from .pea_silo import CAPILLARY_MODELS, PeaSiloParams

_PEA = {f.name: f.default for f in fields(PeaSiloParams)}

#: when the liquid bridges get their surface tension: "before_compaction" (the cloud is
#: compacted with the bridges on, as a wet bed is filled; strong bridges hold the cloud
#: open so that the servo cannot reach the target, see docs/pea_silo.md) or
#: "at_shear_start" (compacted dry, the surface tension switched on for the material and
#: every existing bridge when the shear starts)
BRIDGE_STAGES = ("before_compaction", "at_shear_start")


@dataclass(frozen=True)
class PeaCohesionTestParams(ScenarioParams):
    scenario = "pea_cohesion_test"

    # --- grains and contacts: the pea silo's (PeaSiloParams defaults) --------------
    grain_diameter_m: float = param(_PEA["grain_diameter_m"], "m", "mean pea diameter (pea_silo)", gt=0)
    grain_size_rel_std: float = param(_PEA["grain_size_rel_std"], "1", "relative std of the truncated-Gaussian "
                                      "diameter (pea_silo)", ge=0, lt=0.5)
    grain_density_kg_m3: float = param(_PEA["grain_density_kg_m3"], "kg/m^3", "pea true density (pea_silo)", gt=0)
    young_modulus_Pa: float = param(_PEA["young_modulus_Pa"], "Pa", "modulus setting kn = E d/2 (pea_silo)", gt=0)
    tangential_stiffness_ratio: float = param(_PEA["tangential_stiffness_ratio"], "1", "ks/kn (pea_silo)",
                                              gt=0, le=1.0)
    friction_grain: float = param(_PEA["friction_grain"], "1", "grain-grain sliding friction (pea_silo)", ge=0)
    restitution_grain: float = param(_PEA["restitution_grain"], "1", "grain-grain normal restitution (pea_silo)",
                                     gt=0, le=1)
    capillary_model: str = param(_PEA["capillary_model"], "", "ViscElCap bridge model (pea_silo)",
                                 choices=CAPILLARY_MODELS)
    contact_angle_deg: float = param(_PEA["contact_angle_deg"], "deg", "liquid contact angle (pea_silo)",
                                     ge=0, lt=90)
    bridge_volume_rel: float = param(_PEA["bridge_volume_rel"], "1", "liquid bridge volume / grain volume "
                                     "(pea_silo)", gt=0, lt=0.1)
    # --- the test -------------------------------------------------------------------
    surface_tension_N_per_m: float = param(0.0, "N/m", "surface tension of the liquid bridges (0 = dry grains, "
                                           "no bridges): the variable of the calibration curve c(γ)", ge=0)
    bridges_formed: str = param("at_shear_start", "", "when the bridges get their surface tension: "
                                "'before_compaction' (compacted wet) or 'at_shear_start' (compacted dry, "
                                "switched on for the material and every existing bridge as the shear starts); "
                                "no effect on a dry test", choices=BRIDGE_STAGES, legacy_value="before_compaction")
    normal_stress_Pa: float = param(1000.0, "Pa", "normal stress held on the shear plane (the silo's level: "
                                    "a 0.23 m bed of ~700 kg/m^3 weighs 1.6 kPa)", gt=0)
    n_grains: int = param(500, "1", "grains in the periodic cell (about 8 diameters wide)", ge=50)
    inertial_number: float = param(1e-3, "1", "shear rate as the inertial number I = γ̇ d / sqrt(σ_n/ρ) "
                                   "(quasi-static: I ≤ 1e-3)", gt=0, lt=0.1)
    timestep_fraction: float = param(0.4, "1", "time step / critical step sqrt(m_min/kn) (pea_silo quick and "
                                     "reference)", gt=0, le=1)
    seed: int = param(1, "", "random seed of sizes and the initial cloud", ge=0)

    def check_consistency(self):
        if self.contact_angle_deg >= 90:
            raise ValueError("contact_angle_deg: must be < 90 deg")

    def identity_values(self):
        values = super().identity_values()
        if not self.wet:
            values.pop("bridges_formed", None)   # a dry test has no bridges to form
        return values

    # --- derived ----------------------------------------------------------------------
    @property
    def shear_rate_per_s(self) -> float:
        """γ̇ = I sqrt(σ_n/ρ)/d [1/s]."""
        return self.inertial_number * math.sqrt(self.normal_stress_Pa / self.grain_density_kg_m3) \
            / self.grain_diameter_m

    @property
    def wet(self) -> bool:
        return self.surface_tension_N_per_m > 0


def check_run_options(run: dict) -> dict:
    """Refuse run options that cannot make a shear test (ValueError naming the option)."""
    for name in ("max_shear_strain", "steady_from_strain", "compaction_time_s"):
        v = run.get(name)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
    if run["steady_from_strain"] >= run["max_shear_strain"]:
        raise ValueError(f"steady_from_strain: {run['steady_from_strain']} is not below the shear's end "
                         f"max_shear_strain {run['max_shear_strain']}: no steady window")
    return run


# smoke: a tiny cell, fast shear, short strain (the pipeline and the dry known answer);
# reference: 500 grains, I = 1e-3, 40 % strain, steady from 20 % (docs/pea_silo.md, "Bulk cohesion").
# No quick level: the calibration is a study of the reference's (its table), kept in
# docs/studies/pea_cohesion_test_reference.json and shown beside every quick report.
LEVELS = {
    "smoke": dict(params=dict(n_grains=250, inertial_number=1e-2),
                  run=dict(max_shear_strain=0.25, steady_from_strain=0.1, compaction_time_s=1.0,
                           record_period_s=0.002)),
    "reference": dict(params=dict(),
                      run=dict(max_shear_strain=0.4, steady_from_strain=0.2, compaction_time_s=1.5,
                               record_period_s=0.01)),
}
for _spec in LEVELS.values():
    check_run_options(_spec["run"])
