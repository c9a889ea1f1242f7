"""pea_silo — seed 000's pea silo: fill on a lattice, settle, trim to the bed height
(above the outlet plane or the hopper top: ``bed_datum``), open the slot outlet (the lid
erased at once, or a gate sliding across the slot: ``gate``), record every grain's
crossing of the outlet plane and the free surface of the bed as a camera sees it (top of
the bed in x-bins across the width); stop when every grain has left, when no grain has
left for ``blocked_window_s`` (blocked), or at the level's cap.
Dry: linear spring-dashpot (ViscElMat).  Wet (cohesion_over_cmax > 0): ViscElCap
liquid bridges grain-grain and grain-wall (front/back walls optionally dry:
``front_back_bridges``), bridge force from Rumpf's relation or a surface tension given
directly (``bridge_surface_tension_N_per_m``, the bulk-cohesion calibration).  Per-pair
friction via a MatchMaker.  The load on the bottom (hopper walls + lid) is recorded
before the outlet opens.  The grains left just above the outlet at the end are stored as
the arch.  Runs alone (``yade_noserver -n -x``) or as a yade-batch job; parameters from
``silolib.params.PeaSiloParams``.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade.wrapper import TranslationEngine, ViscElCapMat  # noqa: E402

from analysis import io  # noqa: E402
from analysis.pea_silo import FREE_SURFACE_BINS, FREE_SURFACE_TOP_K, free_surface_profile  # noqa: E402
from silolib import materials, particles  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib.geometry import slot_silo  # noqa: E402
from silolib.params.pea_silo import check_run_options  # noqa: E402
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import (Outflow, add_mesh, add_spheres, engine_list, group_force,  # noqa: E402
                                         labelled, viscel_materials)
from yade_scripts.common.runner import BlowUpGuard, run_scene  # noqa: E402
from yade_scripts.common.stopping import AtRest, StopRule  # noqa: E402

OVERFILL = 1.15           # grains generated / grains estimated for the bed (trimmed after settling)
EMPTY_FRACTION = 1.0      # discharge stops when every grain has left (the last grain's time is a reading of T)
BLOCKED_WINDOW_S = 2.0    # default [s]: no grain leaving for this long with grains left = blocked
ARCH_HEIGHT_D = 2.0       # arch grains: centre below this many mean diameters above the outlet plane
SETTLED_KE_PER_GRAIN = 1e-7  # [J] mean kinetic energy per grain below which the bed is settled
LATTICE_JITTER = 0.5         # lattice jitter, a fraction of the free gap (no two grains overlap)


def materials_for(p, m_mean):
    """Grain, wall and front/back-wall materials giving the wanted contact constants
    (series rule, :func:`silolib.materials.linear_contact_constants`); the front/back
    walls are the wall material itself unless a wet run has ``front_back_bridges`` off
    (then a copy without bridges: same constants, ``Capillar=False``)."""
    grain_grain, grain_wall = materials.linear_contact_constants(
        p.young_modulus_Pa, p.grain_diameter_m, p.tangential_stiffness_ratio, p.restitution_grain,
        p.restitution_wall, m_mean)
    kn_contact = grain_grain["kn"]
    # rolling: YADE combines mR as 2/(1/mR_1 + 1/mR_2) with a zero side dropped, so the same
    # value on both materials gives c_r on grain-grain and grain-wall contacts alike
    common = dict(grain_density_kg_m3=p.grain_density_kg_m3, friction_grain=p.friction_grain,
                  friction_wall=p.friction_wall, mR=p.rolling_damping_m_s, mRtype=1)
    if p.cohesion_over_cmax > 0:
        d = p.grain_diameter_m
        force, gamma = materials.rumpf_surface_tension(p.cohesion_over_cmax * p.cohesion_max_Pa, d,
                                                       1.0 - particles_solid_fraction(), p.contact_angle_deg)
        mapping = "rumpf"
        if p.bridge_surface_tension_N_per_m > 0:
            gamma = p.bridge_surface_tension_N_per_m
            force = materials.capillary_peak_force(d / 2, gamma, p.contact_angle_deg)
            mapping = "surface_tension_given"
        cap = dict(Capillar=True, Vb=p.bridge_volume_rel * math.pi / 6 * d ** 3, gamma=gamma,
                   theta=p.contact_angle_deg, CapillarType=p.capillary_model)  # YADE: theta in degrees
        grain, wallm = viscel_materials(grain_grain, grain_wall, material=ViscElCapMat, **common, **cap)
        front_back = wallm
        if not p.front_back_bridges:
            # YADE's ViscElCap Ip2 makes a bridge only when both materials have Capillar: the
            # same wall constants without it give dry front/back walls
            _, front_back = viscel_materials(grain_grain, grain_wall, material=ViscElCapMat, **common,
                                             **dict(cap, Capillar=False))
            front_back.label = "front_back_wall"
        law = "capillary"
        info = dict(bridge_force_N=force, surface_tension_N_per_m=gamma, bridge_mapping=mapping)
    else:
        grain, wallm = viscel_materials(grain_grain, grain_wall, **common)
        front_back = wallm
        law, info = "linear", {}
    info.update(kn_contact_N_per_m=kn_contact, cn_grain_grain_N_s_per_m=grain_grain["cn"])
    return grain, wallm, front_back, law, kn_contact, info


def particles_solid_fraction():
    from silolib.params.pea_silo import SOLID_FRACTION_ESTIMATE
    return SOLID_FRACTION_ESTIMATE


def free_surface_sampler(outflow, edges):
    """Sampler of the free surface [m]: per x-bin (``edges``), the median top (z + r) of
    the ``FREE_SURFACE_TOP_K`` highest grains above the outlet plane (NaN: empty bin) —
    the top of the bed as a camera through the front wall sees it
    (:func:`analysis.pea_silo.free_surface_profile`)."""
    O = yade.wrapper.Omega()

    def sample():
        xs, tops = [], []
        for i in outflow.grain_ids:
            b = O.bodies[i]
            if b is not None and b.state.pos[2] > outflow.z_outlet:
                xs.append(b.state.pos[0])
                tops.append(b.state.pos[2] + b.shape.radius)
        return free_surface_profile(np.array(xs), np.array(tops), edges, FREE_SURFACE_TOP_K)
    return samplers.Sampler(sample, "m", f"top of the bed in {len(edges) - 1} x-bins across the width (median "
                            f"top of the {FREE_SURFACE_TOP_K} highest grains above the outlet plane; NaN = empty bin)")


def main(ctx):
    # ---- parameters ---------------------------------------------------------------
    p, run = ctx.params, check_run_options(ctx.run_options)
    O = yade.wrapper.Omega()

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
    grain_mat, wall_mat, front_back_mat, law, kn, mat_info = materials_for(p, m_mean)
    grain_mat_id = O.materials.append(grain_mat)
    wall_mat_id = O.materials.append(wall_mat)
    # per-pair friction: YADE's default rule takes min(grain, wall) friction angle, which
    # silently capped the grain-wall friction at friction_grain (measured: 0.5 and 0.8 gave
    # identical runs); the MatchMaker sets each pair's coefficient explicitly
    friction_pairs = {(grain_mat_id, grain_mat_id): p.friction_grain,
                      (grain_mat_id, wall_mat_id): p.friction_wall}
    if front_back_mat is wall_mat:
        faces = add_mesh(mesh, wall_mat)
    else:
        # dry front/back walls: their own material (same constants, no bridges, wall friction)
        fb_id = O.materials.append(front_back_mat)
        friction_pairs[(grain_mat_id, fb_id)] = p.friction_wall
        is_fb = np.zeros(len(mesh.faces), bool)
        is_fb[np.concatenate([mesh.groups["front"], mesh.groups["back"]])] = True
        faces = add_mesh(mesh.faces_where(~is_fb), wall_mat)
        fb_faces = add_mesh(mesh.faces_where(is_fb), front_back_mat)
        faces = {k: faces.get(k, []) + fb_faces.get(k, []) for k in set(faces) | set(fb_faces)}
    grains = add_spheres(centres, 0.5 * diam, grain_mat)
    ctx.set_particle_count(len(grains))

    # ---- engines and time step ---------------------------------------------------------
    d_out = 2 * p.grain_diameter_m
    # the sliding gate: the outlet lid translated in +x across the slot from the opening on
    # (dead until then); the facet velocity enters the contact forces, so it drags the grains
    # resting on it as a real slide gate does
    gate = TranslationEngine(ids=faces["outlet_lid"], translationAxis=(1, 0, 0), velocity=p.gate_speed_m_s,
                             dead=True, label="gate")
    O.engines = engine_list(law, gravity=(0, 0, -GRAVITY), hook_period=50, friction_pairs=friction_pairs,
                            kinematic_engines=[gate])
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
    walls = {name: faces[name] for name in ("wall_left", "wall_right", "front", "back", "bottom", "outlet_lid")}
    surface_edges = np.linspace(0.0, p.silo_width_m, FREE_SURFACE_BINS + 1)
    recorded = {
        "discharged_mass": samplers.discharged_mass(outflow),
        "grains_in_silo": samplers.grains_in_silo(outflow),
        "kinetic_energy": samplers.kinetic_energy(),
        "max_overlap_ratio": samplers.max_overlap_ratio(),
        "free_surface_profile": free_surface_sampler(outflow, surface_edges),
    }
    for name, ids in walls.items():
        recorded[f"force_{name}"] = samplers.group_force(
            ids, f"contact force on the {name.replace('_', ' ')} facets (x, y, z)")
    # the lid is erased at the opening (at once, or once the sliding gate is clear): sum only
    # the facets still in the scene
    recorded["force_outlet_lid"] = samplers.Sampler(
        lambda: group_force([i for i in walls["outlet_lid"] if O.bodies[i] is not None]), "N",
        "contact force on the outlet lid / sliding gate facets (x, y, z; 0 once removed)")
    if law == "capillary":
        # through the run context: the law (looked up at every record) restarts its count when a
        # checkpoint is loaded
        recorded["liquid_bridges"] = ((lambda: float(ctx.law_counter("capillaryLaw", "NLiqBridg"))), "1",
                                      "number of liquid bridges")
    ctx.add_samplers(recorded)

    # ---- filling and settling ----------------------------------------------------------
    n_g = len(grains)
    # the lattice column falls from fill_top: settle for at least the fall time (+0.05 s)
    t_fall = math.sqrt(2 * max(fill_top - p.bed_top_m, 0.0) / GRAVITY)
    ctx.run_phase("settle", duration_s=max(run["settle_time_s"], t_fall + 0.3), min_duration_s=t_fall + 0.05,
                  until=AtRest(SETTLED_KE_PER_GRAIN, n_g))
    # trim to the bed height (grains whose top is above it) and let the surface relax
    for i in list(grains):
        b = O.bodies[i]
        if b is not None and b.state.pos[2] + b.shape.radius > p.bed_top_m:
            O.bodies.erase(i)
    outflow.forget([i for i in grains if O.bodies[i] is None])
    grains = [i for i in grains if O.bodies[i] is not None]
    ctx.guard.grain_ids = grains
    ctx.set_particle_count(len(grains))
    # the load on the bottom before opening: -F_z of the hopper walls and the lid over the bed
    # weight (a bed hanging on its walls has < 1); all walls together carry the whole weight.
    # Read from the forces at the relax phase's end (a resumed run has no forces there: the
    # values come back from that phase's end checkpoint)
    load_attrs = {}
    ctx.keep_state(load_before_open=load_attrs)

    def measure_load_before_open():
        weight = float(sum(O.bodies[i].state.mass for i in grains)) * GRAVITY
        fz = {name: float(group_force(ids)[2]) for name, ids in walls.items()}
        load_attrs.update(bottom_load_fraction_at_open=-(fz["bottom"] + fz["outlet_lid"]) / weight,
                          wall_load_fractions_at_open={k: -v / weight for k, v in fz.items()})

    ctx.run_phase("relax", duration_s=0.05, at_end=measure_load_before_open)
    bed_mass = float(sum(O.bodies[i].state.mass for i in grains))
    initial_positions = np.array([tuple(O.bodies[i].state.pos) for i in grains])
    initial_radii = np.array([O.bodies[i].shape.radius for i in grains])

    # ---- discharge ---------------------------------------------------------------------
    lid = list(faces["outlet_lid"])

    def erase_lid():
        for i in lid:
            if O.bodies[i] is not None:
                O.bodies.erase(i)
        labelled("gate").dead = True   # by label: the build's engines are stale after a resume

    outflow.counting = True
    t_open = O.time
    if p.gate == "instant":
        erase_lid()
    else:
        labelled("gate").dead = False
        t_clear = t_open + p.gate_travel_time_s

        def gate_clear():
            # the lid's left edge has passed the slot's right edge: the outlet is fully open
            if not labelled("gate").dead and O.time >= t_clear:
                erase_lid()
        ctx.add_tick_hook(gate_clear)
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
                                         fill_height_m=fill_top, bed_top_m=p.bed_top_m,
                                         stop_empty_fraction=EMPTY_FRACTION, gate=p.gate,
                                         gate_travel_time_s=p.gate_travel_time_s,
                                         free_surface_bin_edges_m=[float(e) for e in surface_edges],
                                         free_surface_top_k=FREE_SURFACE_TOP_K, **load_attrs, **mat_info))


run_scene("pea_silo", main)
