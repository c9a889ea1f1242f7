"""silo_bottoms_2d — seed 002's 2D silos with flat, hopper and double-opening
bottoms: fill a lattice of discs, settle, open the outlet(s), record the discharge
per outlet, the normal force on each bottom segment, the kinetic energy and
snapshots of the grains.  Runs alone (``yade_noserver -n -x``) or as a yade-batch
job; parameters from ``silolib.params.SiloBottoms2DParams``.

Discs are YADE spheres with y translation and x/z rotation blocked
(``add_spheres(in_plane=True)``): 2D motion in the x–z plane, 3D sphere masses.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402

from analysis import io  # noqa: E402
from analysis.silo_bottoms_2d import ARCH_MIN_GRAINS, check_mass_fractions  # noqa: E402  (arch: grains over an outlet)
from silolib import particles  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib import materials as silo_materials  # noqa: E402
from silolib.geometry.box import (outlet_wall_angles_deg, profile_height, profile_max_slope_deg,  # noqa: E402
                                  segments_at_outlets, slot_bottom_height, slot_silo_from_profile,
                                  slot_silo_wall_segments)
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import (Outflow, add_mesh, add_spheres, bodies_in_scene, engine_list,  # noqa: E402
                                         group_force, labelled, viscel_materials)
from yade_scripts.common.runner import BlowUpGuard, run_scene  # noqa: E402
from yade_scripts.common.stopping import AtRest, StopRule  # noqa: E402

FACET_DEPTH_M = 0.02         # depth (y) of the wall facets; discs sit at its middle
LATTICE_GAP = 1.25           # lattice spacing / largest diameter (loose: the lattice must collapse
                             # into a random packing; at 1.02 a square lattice of columns stood)
LATTICE_JITTER = 0.09        # random displacement / spacing (< half the free gap of a large disc)
COMPACTION = 0.3             # settling lasts at least the free fall of this fraction of the fill height
SETTLED_KE_PER_GRAIN = 1e-7  # [J] mean kinetic energy per grain below which the bed is settled
JAM_KE_PER_GRAIN = 1e-9      # [J] ... below which a bed whose outlets stopped counts as at rest (v_rms ~ 3 mm/s)
HOOK_PERIOD = 50             # steps between two run-loop ticks (outflow, recorder, guard)
ARCH_REGION_D = 4.0          # arch snapshots keep grains within half an outlet + this many d_max of it
MAX_ARCH_SNAPSHOTS = 400     # bound on the number of arch snapshots stored per run
# the stop rule's reasons as the run files name them (attribute discharge_end, read by
# analysis.silo_bottoms_2d); a stop at rest is named by rest_kind(): "jammed" or "at rest"
DISCHARGE_END = {"emptied": "empty", "blocked": "no flow", None: "duration"}


def contact_values(p, cap):
    """Grain–grain and grain–wall contact constants (kn, ks, cn [N/m, N s/m]) at the
    damping-ratio cap ``cap`` (series rule: wall = rigid, so grain–wall = 2 × grain–grain
    for kn and, up to critical damping, for cn)."""
    kn_gw, ks_gw = p.wall_contact_stiffness()
    damp = p.contact_damping(cap)
    return (dict(kn=p.kn_grain_N_m, ks=p.ks_grain_N_m, cn=damp["cn_grain"]),
            dict(kn=kn_gw, ks=ks_gw, cn=damp["cn_wall_used"]), damp)


def materials_for(p, cap=None):
    """Grain and wall ViscElMat giving the seed's contact constants at the damping-ratio
    cap ``cap`` (default ``max_damping_ratio``)."""
    gg, gw, damp = contact_values(p, cap)
    grain, wall = viscel_materials(gg, gw, grain_density_kg_m3=p.density_kg_m3,
                                   friction_grain=p.friction_grain, friction_wall=p.friction_wall)
    info = dict(kn_grain_contact_N_per_m=p.kn_grain_N_m, kn_wall_contact_N_per_m=gw["kn"],
                ks_wall_contact_N_per_m=gw["ks"], cn_grain_contact_N_s_per_m=gg["cn"],
                cn_wall_contact_N_s_per_m=gw["cn"],
                damping_ratio_seed_grain=damp["zeta_seed_grain"],
                damping_ratio_seed_wall=damp["zeta_seed_wall"],
                damping_ratio_grain=damp["zeta_grain"], damping_ratio_wall=damp["zeta_wall"])
    return grain, wall, info


def raise_damping(p, grain_mat, wall_mat, wall_mat_id):
    """Set the discharge's dashpots (cap ``max_damping_ratio``) on the two materials and
    on every existing contact.  Ip2_ViscElMat_ViscElMat_ViscElPhys builds a contact's
    ViscElPhys once, when the contact is created, and never updates it, so the contacts
    of the settled bed keep their cn unless it is set on each of them; contacts created
    later take the new material values.  Returns the number of contacts changed."""
    O = yade.wrapper.Omega()
    gg, gw, _ = contact_values(p, p.max_damping_ratio)
    grain_c, wall_c = silo_materials.viscel_material_constants(gg, gw)
    grain_mat.cn, wall_mat.cn = grain_c["cn"], wall_c["cn"]
    # each contact gets what the Ip2 would give a new one: the series value of its two
    # materials' cn (contactParameterCalculation in YADE's ViscoelasticPM.cpp)
    series = {False: 1.0 / (2.0 / grain_c["cn"]), True: 1.0 / (1.0 / grain_c["cn"] + 1.0 / wall_c["cn"])}
    n = 0
    for I in O.interactions:
        if not I.isReal:
            continue
        on_wall = (O.bodies[I.id1].material.id == wall_mat_id or O.bodies[I.id2].material.id == wall_mat_id)
        I.phys.cn = series[on_wall]
        n += 1
    return n


def contact_dashpot_ranges(wall_mat_id) -> dict:
    """(min, max) of the normal dashpot cn [N s/m] over the real grain–grain and
    grain–wall contacts now (a check that every contact carries the intended value)."""
    O = yade.wrapper.Omega()
    vals = {"grain": [], "wall": []}
    for I in O.interactions:
        if I.isReal:
            on_wall = (O.bodies[I.id1].material.id == wall_mat_id or O.bodies[I.id2].material.id == wall_mat_id)
            vals["wall" if on_wall else "grain"].append(float(I.phys.cn))
    return {f"contact_cn_{k}_range_N_s_per_m": ([min(v), max(v)] if v else []) for k, v in vals.items()}


def main(ctx):
    # ---- parameters ---------------------------------------------------------------
    p, run = ctx.params, ctx.run_options
    # the equal-mass comparison's fractions (a run option, read back by the analysis)
    check_mass_fractions(run.get("mass_fractions", ()))
    O = yade.wrapper.Omega()
    W, n_out, w_out, angle = p.silo_width_m, p.n_outlets, p.outlet_width_m, p.hopper_angle_deg
    cell = W / n_out
    y_mid = 0.5 * FACET_DEPTH_M

    # ---- grains: bidisperse discs on a lattice above the bottom ---------------------
    diam = particles.bidisperse_diameters(p.diameter_small_m, p.n_small, p.diameter_large_m,
                                          p.n_large, seed=p.seed)
    spacing = LATTICE_GAP * diam.max()

    polylines, _, _ = p.bottom_profile()
    if p.lambda_roof:
        slope = profile_max_slope_deg(polylines)

        def above_bottom(pts):
            zb = profile_height(pts[:, 0], polylines)
            return pts[:, 2] >= zb + 0.5 * spacing / math.cos(math.radians(slope)) + 1e-4
    else:
        def above_bottom(pts):
            zb = slot_bottom_height(pts[:, 0], W, w_out, angle, n_out)
            # the lattice place must clear the inclined wall by half a spacing (normal distance)
            return pts[:, 2] >= zb + 0.5 * spacing / math.cos(math.radians(angle)) + 1e-4

    centres = particles.loose_lattice((0, y_mid - 0.501 * spacing, 0), (W, y_mid + 0.501 * spacing, 20 * p.silo_height_m),
                                      spacing, p.n_grains, seed=p.seed, inside=above_bottom,
                                      jitter=LATTICE_JITTER)
    centres[:, 1] = y_mid
    fill_top = max(p.silo_height_m, centres[:, 2].max() + spacing)

    # ---- geometry -------------------------------------------------------------------
    if p.lambda_roof:
        mesh, seg_len = slot_silo_from_profile(W, FACET_DEPTH_M, fill_top, polylines, p.bottom_profile()[1],
                                               n_segments=p.n_bottom_segments)
    else:
        mesh, seg_len = slot_silo_wall_segments(W, FACET_DEPTH_M, fill_top, w_out, angle, n_out,
                                                n_segments=p.n_bottom_segments, with_front_back=False)
    seg_at_outlets = segments_at_outlets(polylines, p.n_bottom_segments)
    wall_angles = outlet_wall_angles_deg(polylines)
    settle_cap = p.settle_damping_cap
    grain_mat, wall_mat, mat_info = materials_for(p)      # the discharge's contacts (recorded)
    if p.damping_switch:                                  # the bed settles with the lesser dashpots
        grain_mat, wall_mat, _ = materials_for(p, settle_cap)
    gid = O.materials.append(grain_mat)
    wid = O.materials.append(wall_mat)
    faces = add_mesh(mesh, wall_mat)
    grains = add_spheres(centres, 0.5 * diam, grain_mat, in_plane=True)
    ctx.set_particle_count(len(grains))
    normals = mesh.normals()
    face_index = {int(b): k for k, b in enumerate(faces["all"])}
    segments = [faces[f"bottom_segment_{k}"] for k in range(p.n_bottom_segments)]
    seg_normals = [[normals[face_index[i]] for i in ids] for ids in segments]

    # ---- engines and time step --------------------------------------------------------
    O.engines = engine_list("linear", gravity=(0, 0, -GRAVITY), damping=p.fill_damping,
                            hook_period=HOOK_PERIOD,
                            friction_pairs={(gid, gid): p.friction_grain, (gid, wid): p.friction_wall})
    force_sum = dict(f=np.zeros(len(segments)), n=0)
    ctx.keep_state(force_sum=force_sum)   # filled by a tick hook: saved with the checkpoints

    def segment_normal_force_now():
        out = np.zeros(len(segments))
        for k, (ids, ns) in enumerate(zip(segments, seg_normals)):
            for i, n in zip(ids, ns):
                f = O.forces.f(i)
                out[k] -= f[0] * n[0] + f[1] * n[1] + f[2] * n[2]   # force into the wall
        return out

    def accumulate_segment_force():
        force_sum["f"] += segment_normal_force_now()
        force_sum["n"] += 1

    def segment_normal_force():
        """Mean over the hook-period samples since the last record (time average)."""
        if force_sum["n"] == 0:
            return segment_normal_force_now()
        mean = force_sum["f"] / force_sum["n"]
        force_sum.update(f=np.zeros(len(segments)), n=0)
        return mean

    ctx.outflow = outflow = Outflow(grains, z_exit=-2.0 * p.d_max())   # logs each exit's x: the outlet used
    ctx.add_tick_hook(accumulate_segment_force)   # every hook period, before the outflow scan
    O.dt = p.timestep()
    masses = np.array([O.bodies[i].state.mass for i in grains])
    total_mass = float(masses.sum())
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=2 * total_mass * GRAVITY * (fill_top + 0.1),
                            box=((-0.5 * spacing, y_mid - 1e-3, -1.0), (W + 0.5 * spacing, y_mid + 1e-3, fill_top + spacing)),
                            allowed_below_z=0.0, grain_ids=grains)

    # ---- recorder --------------------------------------------------------------------
    def per_outlet(values):
        out = np.zeros(n_out)
        for x, v in values:
            out[min(int(x // cell), n_out - 1)] += v
        return out

    def discharged_mass():
        return per_outlet(zip(outflow.exit_x, outflow.exit_mass))

    def discharged_count():
        return per_outlet((x, 1.0) for x in outflow.exit_x)

    centres_x = p.outlet_centres_m()
    over_half = 0.5 * w_out + p.d_max()

    def grains_in_cells():
        pos = [O.bodies[i].state.pos for i in outflow.grain_ids if O.bodies[i] is not None]
        return per_outlet((q[0], 1.0) for q in pos if q[2] > 0.0)

    def grains_over_outlets():
        out = np.zeros(n_out)
        for i in outflow.grain_ids:
            q = O.bodies[i].state.pos
            if q[2] > 0.0:
                for j, xc in enumerate(centres_x):
                    if abs(q[0] - xc) < over_half:
                        out[j] += 1
        return out

    recorded = {
        "discharged_mass": (discharged_mass, "kg", "mass of grains that left, per outlet (left to right)"),
        "discharged_count": (discharged_count, "1", "number of grains that left, per outlet"),
        "grains_in_cell": (grains_in_cells, "1", "grains above the outlet plane in each outlet's share of the width"),
        "grains_over_outlet": (grains_over_outlets, "1", "grains above the outlet plane within half an outlet width + d_max of its centre"),
        "kinetic_energy": samplers.kinetic_energy(),
        "bottom_segment_normal_force": (segment_normal_force, "N", "normal force of the grains on each bottom segment (left to right), mean over the record period (sampled every hook period)"),
        "bottom_segment_force": ((lambda: np.array([group_force(ids) for ids in segments])), "N",
                                 "contact force on each bottom segment (x, y, z)"),
        "force_wall_left": samplers.group_force(faces["wall_left"], "contact force on the left wall"),
        "force_wall_right": samplers.group_force(faces["wall_right"], "contact force on the right wall"),
    }
    ctx.add_samplers(recorded)

    # ---- filling and settling ----------------------------------------------------------
    n_g = len(grains)
    t_fall = math.sqrt(2 * COMPACTION * float(centres[:, 2].max()) / GRAVITY)
    ctx.run_phase("settle", duration_s=run["settle_time_s"], min_duration_s=0.15 + t_fall,
                  until=AtRest(SETTLED_KE_PER_GRAIN, n_g))
    labelled("newton").damping = 0.0   # by label: an engine held across a phase is stale after a resume
    # the discharge's dashpots (over-damped when max_damping_ratio > 1) replace the
    # settling's on the materials and on every contact of the settled bed, with the step
    # their damped critical step allows (p.discharge_timestep(); the relax phase lets the
    # bed adjust to them before the outlets open)
    # materials by id: the Python objects of the build are stale after a resume (O.load)
    n_switched = raise_damping(p, O.materials[gid], O.materials[wid], wid) if p.damping_switch else 0
    O.dt = p.discharge_timestep()
    ctx.run_phase("relax", duration_s=0.05)

    def snapshot():
        ids = sorted(i for i in outflow.grain_ids if O.bodies[i] is not None)
        pos = np.array([[O.bodies[i].state.pos[0], O.bodies[i].state.pos[2]] for i in ids]).reshape(-1, 2)
        vel = np.array([[O.bodies[i].state.vel[0], O.bodies[i].state.vel[2]] for i in ids]).reshape(-1, 2)
        return O.time, np.array(ids, int), pos, vel

    snaps = [snapshot()]
    bed_mass = float(sum(O.bodies[i].state.mass for i in outflow.grain_ids))
    t0, ids0, pos0, _ = snaps[0]
    radii0 = np.array([O.bodies[int(i)].shape.radius for i in ids0])

    # ---- discharge ---------------------------------------------------------------------
    for i in faces["outlet_lid"]:
        O.bodies.erase(i)
    outflow.counting = True
    t_open = O.time
    duration = run["discharge_time_s"]
    n_snap = int(run["n_snapshots"])
    snap_times = [t_open + duration * k / max(n_snap - 1, 1) for k in range(1, n_snap)]
    no_flow_stop = float(run.get("stop_after_no_flow_s", duration))

    # arch snapshots: when an outlet has let no grain out for arch_window_s, the grains
    # within ARCH_REGION_D large diameters of its edges are stored once per stop (the
    # analysis finds the arch in them: analysis.silo_bottoms_2d.arch_grains)
    arch_window = float(run["arch_window_s"])
    last_exit = [t_open] * n_out
    armed = [True] * n_out
    seen_exits = dict(n=0)
    arch_snaps = []
    arch_radius = 0.5 * w_out + ARCH_REGION_D * p.d_max()

    def arch_snapshot(j):
        xc = centres_x[j]
        rows = []
        for i, b in bodies_in_scene(outflow.grain_ids, O.bodies):
            q = b.state.pos
            if (q[0] - xc) ** 2 + q[2] ** 2 < arch_radius ** 2:
                rows.append((len(arch_snaps), i, q[0], q[2], b.shape.radius))
        arch_snaps.append((O.time, j, rows))

    def watch_arches():
        ex_x, ex_t = outflow.exit_x, outflow.exit_time
        for k in range(seen_exits["n"], len(ex_x)):
            j = min(int(ex_x[k] // cell), n_out - 1)
            last_exit[j], armed[j] = ex_t[k], True
        seen_exits["n"] = len(ex_x)
        for j in range(n_out):
            if armed[j] and O.time - last_exit[j] >= arch_window and len(arch_snaps) < MAX_ARCH_SNAPSHOTS:
                armed[j] = False
                arch_snapshot(j)

    def rest_kind():
        """A bed at rest is "jammed" when every outlet that still has grains over it has
        at least ARCH_MIN_GRAINS there (arched), else "at rest" (the grains left lie
        beside emptied outlets)."""
        over = grains_over_outlets()
        return "jammed" if all(n == 0 or n >= ARCH_MIN_GRAINS for n in over) and max(over) > 0 else "at rest"

    # the discharge ends when every grain has left, when none has left for
    # stop_after_no_flow_s, or when none has left for the arch window and the bed is at
    # rest (kinetic energy per grain below JAM_KE_PER_GRAIN, ~3 mm/s rms).  Nothing drives
    # the bed (no vibration, no moving wall); stopping at rest is the assumption that a bed
    # at rest stays at rest.
    stop = StopRule(outflow, emptied_fraction=1.0, blocked_window_s=no_flow_stop,
                    at_rest=AtRest(JAM_KE_PER_GRAIN, after_no_exit_s=arch_window, name=rest_kind))
    ctx.keep_state(snaps=snaps, snap_times=snap_times, arch_snaps=arch_snaps, last_exit=last_exit, armed=armed,
                   seen_exits=seen_exits, stop=stop)   # changed by discharge_step: saved with the checkpoints

    def discharge_step():
        if snap_times and O.time >= snap_times[0]:
            snap_times.pop(0)
            snaps.append(snapshot())
        watch_arches()
        return stop.until()

    reason = ctx.run_phase("discharge", duration_s=duration, until=discharge_step, min_duration_s=0.0)
    if len(snaps) < n_snap and outflow.grain_ids:
        snaps.append(snapshot())

    # ---- output ------------------------------------------------------------------------
    fields = {
        "initial_ids": io.Series(ids0, "1", "body ids of the grains when the outlet opened"),
        "initial_positions_xz": io.Series(pos0, "m", "grain centres (x, z) when the outlet opened"),
        "initial_radii": io.Series(radii0, "m", "grain radii, same order as initial_ids"),
        "exit_time": io.Series(np.array(outflow.exit_time), "s", "time each discharged grain left"),
        "exit_mass": io.Series(np.array(outflow.exit_mass), "kg", "mass of each discharged grain"),
        "exit_x": io.Series(np.array(outflow.exit_x), "m", "x of each discharged grain when it left"),
        "exit_id": io.Series(np.array(outflow.exit_id, int), "1", "body id of each discharged grain"),
        "segment_length": io.Series(seg_len, "m", "length of each bottom segment in the x-z plane"),
        "outlet_centres": io.Series(np.array(p.outlet_centres_m()), "m", "x of each outlet's centre"),
        "snapshot_time": io.Series(np.array([s[0] for s in snaps]), "s", "time of each snapshot"),
        "outlet_segments": io.Series(np.array(seg_at_outlets, int), "1",
                                     "bottom segments that touch an outlet edge (numbered from the left)"),
        "bottom_profile_xz": io.Series(np.array([q for line in polylines for q in list(line) + [(np.nan, np.nan)]],
                                                float), "m", "bottom outline (x, z), pieces separated by NaN rows"),
    }
    arch_rows = np.array([r for _, _, rows in arch_snaps for r in rows], float).reshape(-1, 5)
    fields["arch_snapshot_time"] = io.Series(np.array([a[0] for a in arch_snaps], float), "s",
                                             "time of each arch snapshot (an outlet without exit for arch_window_s)")
    fields["arch_snapshot_outlet"] = io.Series(np.array([a[1] for a in arch_snaps], int), "1",
                                               "outlet (0 = left) of each arch snapshot")
    fields["arch_snapshot_grains"] = io.Series(arch_rows, "1, 1, m, m, m",
                                               "grains near the stopped outlet: snapshot index, body id, x, z, radius")
    for k, (_, ids, pos, vel) in enumerate(snaps):
        fields[f"snapshot_{k}_ids"] = io.Series(ids, "1", f"body ids in snapshot {k}")
        fields[f"snapshot_{k}_positions_xz"] = io.Series(pos, "m", f"grain centres (x, z) in snapshot {k}")
        fields[f"snapshot_{k}_velocities_xz"] = io.Series(vel, "m/s", f"grain velocities (x, z) in snapshot {k}")
    ctx.finish(fields=fields, attrs=dict(outlet_open_time_s=t_open, bed_mass_kg=bed_mass,
                                         n_grains_bed=int(len(ids0)), end_reason=reason,
                                         discharge_end=DISCHARGE_END.get(stop.reason, stop.reason),
                                         discharge_end_kinetic_energy_J=stop.kinetic_energy_J,
                                         discharge_end_time_s=float(O.time),
                                         timestep_fraction=O.dt / p.critical_timestep_s(),
                                         critical_timestep_s=p.critical_timestep_s(),
                                         fill_height_m=fill_top, pressure_thickness_m=p.pressure_thickness_m,
                                         n_outlets=n_out, outlet_width_m=w_out, hopper_angle_deg=angle,
                                         n_snapshots=len(snaps), double_bottom_reading=p.double_bottom_reading,
                                         outlet_wall_angles_deg=[list(a) for a in wall_angles],
                                         settle_timestep_s=p.timestep(), discharge_timestep_s=p.discharge_timestep(),
                                         damped_critical_timestep_s=p.damped_critical_timestep_s(),
                                         settle_damping_ratio_grain=p.contact_damping(settle_cap)["zeta_grain"],
                                         damping_switched_contacts=int(n_switched),
                                         **contact_dashpot_ranges(wid), **mat_info))


run_scene("silo_bottoms_2d", main)
