"""pea_silo — seed 000's pea silo: fill on a lattice, settle, trim to the bed height,
open the slot outlet, record every grain's crossing of the outlet plane; stop when 99.5 %
has left, when no grain has left for ``blocked_window_s`` (blocked), or at the level's cap.
Dry: linear spring-dashpot (ViscElMat).  Wet (cohesion_over_cmax > 0): ViscElCap
liquid bridges grain-grain and grain-wall, bridge force from Rumpf's relation, surface
tension for the chosen Willett-type model.  Per-pair friction via a MatchMaker.  The
grains left just above the outlet at the end are stored as the arch.  Runs alone
(``yade_noserver -n -x``) or as a yade-batch job; parameters from
``silolib.params.PeaSiloParams``.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade.wrapper import ViscElMat, ViscElCapMat  # noqa: E402

from analysis import io  # noqa: E402
from silolib import materials, particles  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib.geometry import slot_silo  # noqa: E402
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import Outflow, add_mesh, add_spheres, engine_list  # noqa: E402
from yade_scripts.common.runner import BlowUpGuard, main_guard, start  # noqa: E402
from yade_scripts.common.stopping import AtRest, StopRule  # noqa: E402

OVERFILL = 1.15           # grains generated / grains estimated for the bed (trimmed after settling)
EMPTY_FRACTION = 0.995    # discharge stops when this fraction of the bed mass has left
BLOCKED_WINDOW_S = 2.0    # default [s]: no grain leaving for this long with grains left = blocked
ARCH_HEIGHT_D = 2.0       # arch grains: centre below this many mean diameters above the outlet plane
SETTLED_KE_PER_GRAIN = 1e-7  # [J] mean kinetic energy per grain below which the bed is settled
LATTICE_JITTER = 0.5         # lattice jitter, a fraction of the free gap (no two grains overlap)


def materials_for(p, m_mean):
    """Grain and wall materials giving the wanted contact constants (series rule)."""
    kn_contact = p.young_modulus_Pa * p.grain_diameter_m / 2.0       # kn = E d/2 (E r)
    ks_contact = p.tangential_stiffness_ratio * kn_contact
    kn_g, kn_w = materials.series_material_constants(kn_contact, kn_contact)
    ks_g, ks_w = materials.series_material_constants(ks_contact, ks_contact)
    cn_gg = materials.dashpot_from_restitution(p.restitution_grain, kn_contact, m_mean / 2)
    cn_gw = materials.dashpot_from_restitution(p.restitution_wall, kn_contact, m_mean)
    cn_g, cn_w = materials.series_material_constants(cn_gg, min(cn_gw, 2 * cn_gg))
    # rolling: YADE combines mR as 2/(1/mR_1 + 1/mR_2) with a zero side dropped, so the same
    # value on both materials gives c_r on grain-grain and grain-wall contacts alike
    rolling = dict(mR=p.rolling_damping_m_s, mRtype=1)
    common = dict(kn=kn_g, ks=ks_g, cn=cn_g, cs=0.0, density=p.grain_density_kg_m3,
                  frictionAngle=math.atan(p.friction_grain), **rolling)
    wall = dict(kn=kn_w, ks=ks_w, cn=cn_w, cs=0.0, density=1000.0,
                frictionAngle=math.atan(p.friction_wall), **rolling)
    if p.cohesion_over_cmax > 0:
        d = p.grain_diameter_m
        force = materials.rumpf_bridge_force(p.cohesion_over_cmax * p.cohesion_max_Pa, d,
                                             1.0 - particles_solid_fraction())
        gamma = materials.surface_tension_for_force(force, d / 2, p.contact_angle_deg)
        cap = dict(Capillar=True, Vb=p.bridge_volume_rel * math.pi / 6 * d ** 3, gamma=gamma,
                   theta=p.contact_angle_deg, CapillarType=p.capillary_model)  # YADE: theta in degrees
        grain = ViscElCapMat(**common, **cap)
        wallm = ViscElCapMat(**wall, **cap)
        law = "capillary"
        info = dict(bridge_force_N=force, surface_tension_N_per_m=gamma)
    else:
        grain, wallm, law, info = ViscElMat(**common), ViscElMat(**wall), "linear", {}
    info.update(kn_contact_N_per_m=kn_contact, cn_grain_grain_N_s_per_m=cn_gg)
    return grain, wallm, law, kn_contact, info


def particles_solid_fraction():
    from silolib.params.pea_silo import SOLID_FRACTION_ESTIMATE
    return SOLID_FRACTION_ESTIMATE


def main():
    # ---- parameters ---------------------------------------------------------------
    ctx = start("pea_silo")
    if ctx is None:
        return
    p, run = ctx.params, ctx.run_options
    O = yade.wrapper.Omega()
    O.reset()

    # ---- grains (sizes and a loose lattice above the outlet) -----------------------
    n_grains = int(math.ceil(OVERFILL * p.estimated_grain_count()))
    diam = particles.truncated_gaussian_diameters(p.grain_diameter_m, p.grain_size_rel_std,
                                                  n_grains, seed=p.seed)
    spacing = 1.02 * diam.max()
    half_w, hh = 0.5 * p.silo_width_m, p.hopper_height_m

    def inside_hopper(pts):
        z = pts[:, 2]
        half = 0.5 * p.outlet_width_m + (half_w - 0.5 * p.outlet_width_m) * np.clip(z / hh, 0, 1)
        return np.abs(pts[:, 0] - half_w) <= half - 0.5 * spacing

    centres = particles.loose_lattice((0, 0, 0), (p.silo_width_m, p.silo_depth_m, 50 * p.silo_height_m),
                                      spacing, n_grains, seed=p.seed, inside=inside_hopper,
                                      jitter=LATTICE_JITTER, max_diameter=float(diam.max()))
    fill_top = max(p.silo_height_m, centres[:, 2].max() + spacing)

    # ---- geometry --------------------------------------------------------------------
    wall_top = fill_top + 3 * spacing   # walls a little above the highest lattice grain
    mesh = slot_silo(p.silo_width_m, p.silo_depth_m, wall_top, p.outlet_width_m,
                     hopper_angle_deg=p.hopper_angle_deg, n_outlets=1, n_bottom_segments=2,
                     with_top=True)   # lid: a grain kicked up while the lattice collapses stays inside
    m_mean = p.grain_density_kg_m3 * math.pi / 6 * p.grain_diameter_m ** 3
    grain_mat, wall_mat, law, kn, mat_info = materials_for(p, m_mean)
    grain_mat_id = O.materials.append(grain_mat)
    wall_mat_id = O.materials.append(wall_mat)
    # per-pair friction: YADE's default rule takes min(grain, wall) friction angle, which
    # silently capped the grain-wall friction at friction_grain (measured: 0.5 and 0.8 gave
    # identical runs); the MatchMaker sets each pair's coefficient explicitly
    friction_pairs = {(grain_mat_id, grain_mat_id): p.friction_grain,
                      (grain_mat_id, wall_mat_id): p.friction_wall}
    faces = add_mesh(mesh, wall_mat)
    grains = add_spheres(centres, 0.5 * diam, grain_mat)
    ctx.set_particle_count(len(grains))

    # ---- engines and time step ---------------------------------------------------------
    d_out = 2 * p.grain_diameter_m
    O.engines = engine_list(law, gravity=(0, 0, -GRAVITY), hook_period=50, friction_pairs=friction_pairs)
    ctx.outflow = outflow = Outflow(grains, z_exit=-d_out)
    m_min = p.grain_density_kg_m3 * math.pi / 6 * diam.min() ** 3
    O.dt = p.timestep_fraction * materials.linear_critical_timestep(m_min, kn)
    masses = p.grain_density_kg_m3 * math.pi / 6 * diam ** 3
    total_mass = float(masses.sum())
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=2 * total_mass * GRAVITY * (fill_top + 0.1),
                            box=((-0.5 * spacing, -0.5 * spacing, -1.0),
                                 (p.silo_width_m + 0.5 * spacing, p.silo_depth_m + 0.5 * spacing,
                                  wall_top + spacing)),
                            allowed_below_z=0.0, grain_ids=grains)

    # ---- recorder --------------------------------------------------------------------
    walls = {name: faces[name] for name in ("wall_left", "wall_right", "front", "back", "bottom")}
    recorded = {
        "discharged_mass": samplers.discharged_mass(outflow),
        "grains_in_silo": samplers.grains_in_silo(outflow),
        "kinetic_energy": samplers.kinetic_energy(),
        "max_overlap_ratio": samplers.max_overlap_ratio(),
    }
    for name, ids in walls.items():
        recorded[f"force_{name}"] = samplers.group_force(
            ids, f"contact force on the {name.replace('_', ' ')} facets (x, y, z)")
    if law == "capillary":
        # through the run context: the law (looked up at every record) restarts its count when a
        # checkpoint is loaded
        recorded["liquid_bridges"] = ((lambda: float(ctx.law_counter("capillaryLaw", "NLiqBridg"))), "1",
                                      "number of liquid bridges")
    ctx.add_samplers(recorded)

    # ---- filling and settling ----------------------------------------------------------
    n_g = len(grains)
    # the lattice column falls from fill_top: settle for at least the fall time (+0.05 s)
    t_fall = math.sqrt(2 * max(fill_top - p.bed_height_m, 0.0) / GRAVITY)
    ctx.run_phase("settle", duration_s=max(run["settle_time_s"], t_fall + 0.3), min_duration_s=t_fall + 0.05,
                  until=AtRest(SETTLED_KE_PER_GRAIN, n_g))
    # trim to the bed height (grains whose top is above it) and let the surface relax
    for i in list(grains):
        b = O.bodies[i]
        if b is not None and b.state.pos[2] + b.shape.radius > p.bed_height_m:
            O.bodies.erase(i)
    outflow.forget([i for i in grains if O.bodies[i] is None])
    grains = [i for i in grains if O.bodies[i] is not None]
    ctx.guard.grain_ids = grains
    ctx.set_particle_count(len(grains))
    ctx.run_phase("relax", duration_s=0.05)
    bed_mass = float(sum(O.bodies[i].state.mass for i in grains))
    initial_positions = np.array([tuple(O.bodies[i].state.pos) for i in grains])
    initial_radii = np.array([O.bodies[i].shape.radius for i in grains])

    # ---- discharge ---------------------------------------------------------------------
    for i in faces["outlet_lid"]:
        O.bodies.erase(i)
    outflow.counting = True
    t_open = O.time
    window = float(run.get("blocked_window_s", BLOCKED_WINDOW_S))
    stop = StopRule(outflow, bed_mass_kg=bed_mass, emptied_fraction=EMPTY_FRACTION, blocked_window_s=window)
    reason = ctx.run_phase("discharge", duration_s=run["max_discharge_time_s"], until=stop.until,
                           min_duration_s=0.05)
    remaining = [i for i in grains if O.bodies[i] is not None and O.bodies[i].state.pos[2] > 0]
    blocked = reason == "condition" and stop.reason == "blocked"
    # the arch: grains left just above the outlet (centre below ARCH_HEIGHT_D mean diameters,
    # horizontally within one diameter of the slot) when the flow stopped
    half_out = 0.5 * p.outlet_width_m + p.grain_diameter_m
    arch = [i for i in remaining if O.bodies[i].state.pos[2] < ARCH_HEIGHT_D * p.grain_diameter_m
            and abs(O.bodies[i].state.pos[0] - half_w) <= half_out]

    # ---- output ------------------------------------------------------------------------
    fields = {
        "initial_positions": io.Series(initial_positions, "m", "grain centres when the outlet opened"),
        "initial_radii": io.Series(initial_radii, "m", "grain radii when the outlet opened"),
        "final_positions": io.Series(np.array([tuple(O.bodies[i].state.pos) for i in remaining]).reshape(-1, 3),
                                     "m", "centres of the grains left in the silo at the end"),
        "final_ids": io.Series(np.array(remaining, int), "1", "body ids of the grains left in the silo"),
        "exit_time": io.Series(np.array(outflow.exit_time), "s", "time each discharged grain left"),
        "exit_mass": io.Series(np.array(outflow.exit_mass), "kg", "mass of each discharged grain"),
        "exit_cross_time": io.Series(np.array(outflow.exit_cross_times()), "s",
                                     "time each discharged grain first crossed the outlet plane z = 0"),
        "arch_ids": io.Series(np.array(arch, int), "1",
                              f"ids of the grains left within {ARCH_HEIGHT_D} d above the outlet (the arch if blocked)"),
        "arch_positions": io.Series(np.array([tuple(O.bodies[i].state.pos) for i in arch]).reshape(-1, 3), "m",
                                    "centres of the arch grains"),
    }
    ctx.finish(fields=fields, attrs=dict(outlet_open_time_s=t_open, bed_mass_kg=bed_mass,
                                         n_grains_bed=len(grains), blocked=bool(blocked),
                                         end_reason=reason, contact_law=law, blocked_window_s=window,
                                         discharge_capped=bool(reason == "duration"), timestep_fraction=p.timestep_fraction,
                                         critical_timestep_s=O.dt / p.timestep_fraction,
                                         fill_height_m=fill_top, **mat_info))


main_guard(main)
