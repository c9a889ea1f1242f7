"""pea_cohesion_test — the virtual material test of the wet pea packing (issue 17): the
pea silo's grains and contact law (linear spring–dashpot; ViscElCap liquid bridges of
surface tension ``surface_tension_N_per_m``, none when 0) in a periodic cell without
gravity; compacted isotropically to ``normal_stress_Pa``, then sheared (simple shear,
x along z) at the inertial number ``inertial_number`` with the normal stress held by a
servo on the cell height and the lateral sizes fixed.  The stress tensor is recorded
along the shear; the Mohr–Coulomb intercept over several normal stresses
(:mod:`analysis.pea_cohesion_test`) is the bulk cohesion of the DEM material.

Stress: σ = (1/V) Σ f ⊗ l over the interactions (f the force on the second body, l the
branch vector from the first to the second; tension positive, as YADE's
``utils.getStress``).  The recorded tensor counts only the forces the law applies: a
ViscElCap interaction whose bridge is stretched (gap > 0) applies its capillary normal
force only, while its ``shearForce`` keeps the value of its last contact, which
``utils.getStress`` adds in.  The servo uses ``utils.getStress`` (C++, every tick) and
the run file holds both, so the difference is visible.

Runs alone (``yade_noserver -n -x``) or as a yade-batch job; parameters from
``silolib.params.pea_cohesion_test.PeaCohesionTestParams``.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import ViscElCapMat, ViscElMat  # noqa: E402

from analysis import io  # noqa: E402
from silolib import materials, particles  # noqa: E402
from silolib.geometry.periodic import StressServo, periodic_cell_size, periodic_random_cloud  # noqa: E402
from silolib.params.pea_cohesion_test import check_run_options  # noqa: E402
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import add_spheres, engine_list, labelled, viscel_materials  # noqa: E402
from yade_scripts.common.runner import BlowUpGuard, run_scene  # noqa: E402

INITIAL_SOLID_FRACTION = 0.3   # the loose cloud (random addition places spheres up to ~0.35)
HOOK_PERIOD = 10               # steps between two ticks: servo, recorder, guard (the servo needs them often)
COMPACTION_INERTIAL_NUMBER = 1e-2   # cap of the compaction strain rate, as an inertial number
SERVO_LOOP = 0.5               # fraction of the estimated strain error corrected per tick
SERVO_INTEGRAL_TICKS = 50      # integral time of the PI servo, in ticks (removes the droop of a flowing bed)
COMPACT_TOLERANCE = 0.05       # compaction done: every axis within 5 % of the target ...
COMPACT_HOLD_TICKS = 50        # ... for this many ticks in a row
SHEAR_SERVO_RATE_FACTOR = 1.0  # cap of the cell-height rate during shear, in units of the shear rate


def contact_stress(O):
    """The stress tensor [Pa] (tension positive) of the forces the contact law applies:
    (1/V) Σ f ⊗ l with l = x2 + (cell shift) − x1 and f the force on body 2; a stretched
    bridge (penetration < 0) contributes its normal force only (see the module notes)."""
    H = O.cell.hSize
    s = np.zeros((3, 3))
    for I in O.interactions:
        if not I.isReal:
            continue
        ph, g = I.phys, I.geom
        f = np.array(ph.normalForce)
        if g.penetrationDepth >= 0:
            f = f + np.array(ph.shearForce)
        b1, b2 = O.bodies[I.id1], O.bodies[I.id2]
        shift = H * yade.Vector3(*[float(c) for c in I.cellDist])
        l = np.array(b2.state.pos + shift - b1.state.pos)
        s -= np.outer(f, l)
    return s / O.cell.volume


def main(ctx):
    # ---- parameters ---------------------------------------------------------------
    p, run = ctx.params, check_run_options(ctx.run_options)
    O = yade.wrapper.Omega()

    # ---- grains: a loose random cloud in a periodic cube ---------------------------
    diam = particles.truncated_gaussian_diameters(p.grain_diameter_m, p.grain_size_rel_std, p.n_grains, seed=p.seed)
    L0 = periodic_cell_size(diam, INITIAL_SOLID_FRACTION)
    centres = periodic_random_cloud(diam, L0, seed=p.seed)
    O.periodic = True
    O.cell.setBox(L0, L0, L0)

    # ---- material: the pea silo's grain (silolib.materials, same constants) --------
    m_mean = p.grain_density_kg_m3 * math.pi / 6 * p.grain_diameter_m ** 3
    grain_grain, grain_wall = materials.linear_contact_constants(
        p.young_modulus_Pa, p.grain_diameter_m, p.tangential_stiffness_ratio, p.restitution_grain,
        p.restitution_grain, m_mean)
    common = dict(grain_density_kg_m3=p.grain_density_kg_m3, friction_grain=p.friction_grain,
                  friction_wall=p.friction_grain)
    # bridges formed at the shear start are compacted with surface tension 0: the same
    # bridges (created at contact, broken beyond the rupture distance) without force
    switch_on_at_shear = p.wet and p.bridges_formed == "at_shear_start"
    if p.wet:
        cap = dict(Capillar=True, Vb=p.bridge_volume_rel * math.pi / 6 * p.grain_diameter_m ** 3,
                   gamma=0.0 if switch_on_at_shear else p.surface_tension_N_per_m, theta=p.contact_angle_deg,
                   CapillarType=p.capillary_model)
        grain, _ = viscel_materials(grain_grain, grain_wall, material=ViscElCapMat, **common, **cap)
        law = "capillary"
    else:
        grain, _ = viscel_materials(grain_grain, grain_wall, material=ViscElMat, **common)
        law = "linear"
    grain_material_id = O.materials.append(grain)
    grains = add_spheres(centres, 0.5 * diam, grain)
    ctx.set_particle_count(len(grains))
    volume_solid = float(np.sum(math.pi / 6 * diam ** 3))

    # ---- engines and time step ------------------------------------------------------
    O.engines = engine_list(law, gravity=(0.0, 0.0, 0.0), hook_period=HOOK_PERIOD)
    kn = grain_grain["kn"]
    m_min = p.grain_density_kg_m3 * math.pi / 6 * diam.min() ** 3
    O.dt = p.timestep_fraction * materials.linear_critical_timestep(m_min, kn)
    tick_s = HOOK_PERIOD * O.dt
    n_grains = len(grains)
    d2 = p.grain_diameter_m ** 2

    def stiffness():
        """The packing's modulus along an axis from its contacts: dσ_ii/dε_ii = (1/V) Σ kn
        (n_i l_i)² ≈ Z n kn d² ⟨n_i⁴⟩ / (2 V), ⟨n_i⁴⟩ = 1/5 (isotropic): 0 for a cloud
        without contacts (the servo then compresses at its cap)."""
        z = utils.avgNumInteractions()
        return max(z * n_grains * kn * d2 / (10.0 * O.cell.volume), 1e-12)
    target = p.normal_stress_Pa
    rate_scale = math.sqrt(target / p.grain_density_kg_m3) / p.grain_diameter_m   # 1/s per unit inertial number
    compact_cap = COMPACTION_INERTIAL_NUMBER * rate_scale
    gamma_dot = p.shear_rate_per_s
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=1e3 * len(grains) * target * p.grain_diameter_m ** 3,
                            max_overlap_ratio=0.1, grain_ids=grains)

    # ---- the servo (a tick hook: every HOOK_PERIOD steps) ----------------------------
    state = dict(mode="compact", held=0, stress_yade=np.zeros((3, 3)))
    compact_servos = [StressServo(target, compact_cap, SERVO_LOOP, SERVO_INTEGRAL_TICKS) for _ in range(3)]
    shear_servo = StressServo(target, SHEAR_SERVO_RATE_FACTOR * gamma_dot, SERVO_LOOP, SERVO_INTEGRAL_TICKS)

    def servo():
        s = np.array(utils.getStress())
        state["stress_yade"] = s
        if state["mode"] == "compact":
            E = stiffness()
            rates = [sv.rate(-s[i, i], E, tick_s) for i, sv in enumerate(compact_servos)]
            O.cell.velGrad = yade.Matrix3(rates[0], 0, 0, 0, rates[1], 0, 0, 0, rates[2])
            within = all(abs(-s[i, i] - target) <= COMPACT_TOLERANCE * target for i in range(3))
            state["held"] = state["held"] + 1 if within else 0
        else:
            ezz = shear_servo.rate(-s[2, 2], stiffness(), tick_s)
            O.cell.velGrad = yade.Matrix3(0, 0, gamma_dot, 0, 0, 0, 0, 0, ezz)
    ctx.add_tick_hook(servo)

    # ---- recorder --------------------------------------------------------------------
    def shear_strain():
        H = O.cell.hSize
        return H[0, 2] / H[2, 2]          # the tilt of the cell's z edge: the simple-shear strain

    recorded = {
        "stress": samplers.Sampler(lambda: contact_stress(O), "Pa",
                                   "stress tensor of the applied contact forces (tension positive)"),
        "stress_yade": samplers.Sampler(lambda: state["stress_yade"], "Pa",
                                        "utils.getStress at the last servo tick (adds stale shear forces of stretched "
                                        "bridges)"),
        "shear_strain": samplers.Sampler(shear_strain, "1", "simple-shear strain of the cell (tilt of its z edge)"),
        "solid_fraction": samplers.Sampler(lambda: volume_solid / O.cell.volume, "1", "solid fraction of the cell"),
        "cell_height": samplers.Sampler(lambda: O.cell.hSize[2, 2], "m", "height of the cell (z)"),
        "kinetic_energy": samplers.kinetic_energy(),
        "max_overlap_ratio": samplers.max_overlap_ratio(),
    }
    if law == "capillary":
        recorded["liquid_bridges"] = samplers.Sampler(lambda: float(labelled("capillaryLaw").NLiqBridg), "1",
                                                      "number of stretched liquid bridges")
        recorded["bridge_surface_tension"] = samplers.Sampler(
            lambda: max([I.phys.gamma for I in O.interactions if I.isReal] or [0.0]), "N/m",
            "largest surface tension on the cell's interactions (0 while a dry-compacted cell is compacted)")
    ctx.add_samplers(recorded)

    # ---- compaction to the normal stress, then the shear --------------------------------
    reason = ctx.run_phase("compact", duration_s=run["compaction_time_s"],
                           until=lambda: state["held"] >= COMPACT_HOLD_TICKS, min_duration_s=0.0)
    compacted = reason == "condition"
    s = state["stress_yade"]
    if not compacted:
        raise ValueError(f"compaction_time_s: the cell did not reach {target:g} Pa within "
                         f"{100 * COMPACT_TOLERANCE:g} % on every axis in "
                         f"{run['compaction_time_s']} s (stresses {-s[0, 0]:.4g}, {-s[1, 1]:.4g}, {-s[2, 2]:.4g} Pa)")
    solid_fraction_compacted = volume_solid / O.cell.volume
    t_shear = O.time
    if switch_on_at_shear:
        # the Ip2 functor copies gamma only into new interactions and the law reads the
        # interaction's own gamma at every step: both are set (idempotent on a resume)
        O.materials[grain_material_id].gamma = p.surface_tension_N_per_m
        for I in O.interactions:
            if I.phys is not None:
                I.phys.gamma = p.surface_tension_N_per_m
    state["mode"] = "shear"
    ctx.run_phase("shear", duration_s=run["max_shear_strain"] / gamma_dot)

    # ---- output ------------------------------------------------------------------------
    ctx.finish(fields={
        "final_positions": io.Series(np.array([tuple(O.bodies[i].state.pos) for i in grains]), "m",
                                     "grain centres at the end of the shear"),
        "radii": io.Series(0.5 * diam, "m", "grain radii"),
    }, attrs=dict(shear_start_time_s=t_shear, shear_rate_per_s=gamma_dot, contact_law=law,
                  solid_fraction_compacted=solid_fraction_compacted, initial_cell_size_m=L0,
                  kn_contact_N_per_m=kn, servo_stiffness_at_shear_end_Pa=stiffness(), servo_tick_s=tick_s,
                  max_shear_strain=run["max_shear_strain"], steady_from_strain=run["steady_from_strain"],
                  timestep_fraction=p.timestep_fraction, bridges_formed=p.bridges_formed if p.wet else "none",
                  bridge_peak_force_N=(materials.capillary_peak_force(p.grain_diameter_m / 2,
                                                                      p.surface_tension_N_per_m,
                                                                      p.contact_angle_deg) if p.wet else 0.0)))


run_scene("pea_cohesion_test", main)
