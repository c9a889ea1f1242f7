"""vibrating_silo — seed 003's square silo with eight horizontally vibrating wall panels.

Sections: parameters → geometry and materials → engines (one HarmonicMotionEngine per
wall; both panels of a wall in phase, neighbouring walls in opposite phase) →
recorder → pour in batches (walls still unless ``vibrate_during_fill``) → vibrate
until the orifice opens → discharge.  Runs alone (``yade_noserver -n -x``) or as a
yade-batch job; parameters from ``silolib.params.VibratingSiloParams``.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade.wrapper import HarmonicMotionEngine  # noqa: E402

from analysis import io  # noqa: E402
from silolib import particles  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib.geometry.box import vibrating_panel_box  # noqa: E402
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import (Outflow, add_mesh, add_spheres, bodies_in_scene, engine_list,  # noqa: E402
                                         labelled, viscel_materials)
from yade_scripts.common.runner import BlowUpGuard, run_scene  # noqa: E402
from yade_scripts.common.stopping import StopRule  # noqa: E402

WALLS = ("xmin", "xmax", "ymin", "ymax")
# inward unit direction of each wall and its phase sign: x walls move in while y walls move out
WALL_AXIS = {"xmin": (0, +1), "xmax": (0, -1), "ymin": (1, +1), "ymax": (1, -1)}
WALL_PHASE = {"xmin": +1, "xmax": +1, "ymin": -1, "ymax": -1}   # +1: moves inward first
LATTICE_GAP = 1.02          # lattice spacing / largest diameter of a poured batch
LATTICE_JITTER = 0.5         # lattice jitter, a fraction of the free gap (no two grains overlap)
EMPTY_FRACTION = 0.98       # discharge stops when this fraction of the poured mass has left
BLOCKED_WINDOW_S = 0.5      # no grain left for this long = blocked (arch)
MAX_OVERLAP_OVER_RADIUS = 0.5  # blow-up guard bound on the largest overlap / radius
PROFILE_BINS = 10           # velocity profiles across the box: bins of W / 10 (about one coarse grain)


def wall_engines(faces, p, t_start):
    """One HarmonicMotionEngine per wall moving both its panels along the wall normal.

    Displacement of wall w: u_w(t) = s_w A sin(2π f (t − t_start)) along its inward
    normal, s_w = +1 for the x walls and −1 for the y walls (x walls in while y walls
    out, the seed's constant-volume motion).  YADE's engine imposes
    v = −A ω sin(ω t + φ) with t = O.time counted from 0, so φ = −ω t_start ∓ π/2.
    """
    w = 2 * math.pi * p.frequency_Hz
    engines = []
    for wall in WALLS:
        axis, inward = WALL_AXIS[wall]
        sign = inward * WALL_PHASE[wall]          # sign of the displacement along +axis
        amp = [0.0, 0.0, 0.0]
        amp[axis] = p.amplitude_m
        phase = [0.0, 0.0, 0.0]
        # want v = sign A ω cos(ω(t − t0)) = −A ω sin(ω t + φ)  ->  φ = −ω t0 − sign π/2
        phase[axis] = -w * t_start - sign * math.pi / 2
        ids = [i for k in range(p.panels_per_wall) for i in faces[f"panel_{wall}_{k}"]]
        engines.append(HarmonicMotionEngine(ids=ids, A=tuple(amp), f=(p.frequency_Hz,) * 3,
                                            fi=tuple(phase), label=f"vibrate_{wall}", dead=True))
    return engines


def materials_for(p):
    """ViscEl grain and wall materials giving the pair constants of
    :meth:`VibratingSiloParams.contact_constants` through YADE's series rule."""
    c = p.contact_constants()
    grain, wall = viscel_materials(dict(kn=c["kn"], ks=c["ks"], cn=c["cn_gg"], cs=c["cs_gg"]),
                                   dict(kn=c["kn"], ks=c["ks"], cn=c["cn_gw"], cs=c["cs_gw"]),
                                   grain_density_kg_m3=p.grain_density_kg_m3,
                                   friction_grain=p.friction_grain, friction_wall=p.friction_wall)
    return grain, wall, c


class GrainSnapshot:
    """Positions, velocities, masses of the grains in the box, read once per sample."""

    def __init__(self, O, ids):
        self.O, self.ids, self._iter, self._data = O, ids, -1, None

    def get(self):
        O = self.O
        if O.iter != self._iter:
            rows = []
            for _, b in bodies_in_scene(self.ids, O.bodies):
                s = b.state
                rows.append((s.pos[0], s.pos[1], s.pos[2], s.vel[0], s.vel[1], s.vel[2], s.mass,
                             b.shape.radius))
            self._data = np.array(rows, float).reshape(-1, 8)
            self._iter = O.iter
        return self._data


def main(ctx):
    # ---- parameters ---------------------------------------------------------------
    p = ctx.params
    O = yade.wrapper.Omega()

    # ---- grains: sizes, batches ----------------------------------------------------
    diam = particles.truncated_gaussian_diameters(p.grain_diameter_m, p.grain_size_rel_std,
                                                  p.n_grains, seed=p.seed)
    spacing = LATTICE_GAP * diam.max()
    h = 0.5 * p.box_width_m
    per_layer = int(math.floor(p.box_width_m / spacing)) ** 2
    batches = np.array_split(np.arange(p.n_grains), p.n_pour_increments)
    block_height = math.ceil(max(len(b) for b in batches) / per_layer) * spacing
    extension = max(0.0, p.estimated_column_height_m() + 1.5 * block_height + 2 * spacing - p.box_height_m)

    # ---- geometry and materials --------------------------------------------------------
    mesh = vibrating_panel_box(p.box_width_m, p.box_height_m, p.orifice_diameter_m,
                               panels_per_wall=p.panels_per_wall, overhang=p.panel_overhang_m,
                               extension_height=extension, with_top=True)
    grain_mat, wall_mat, contact = materials_for(p)
    gid = O.materials.append(grain_mat)
    wid = O.materials.append(wall_mat)
    faces = add_mesh(mesh, wall_mat)
    panels = {f"{w}_{k}": faces[f"panel_{w}_{k}"] for w in WALLS for k in range(p.panels_per_wall)}
    bottom_ids = faces["bottom"] + faces["outlet_lid"]

    # ---- engines and time step ---------------------------------------------------------
    vib = wall_engines(faces, p, 0.0) if p.vibrating else []
    O.engines = engine_list("linear", gravity=(0, 0, -GRAVITY), kinematic_engines=vib, hook_period=50,
                            friction_pairs={(gid, gid): p.friction_grain, (gid, wid): p.friction_wall})
    O.dt = p.timestep_s()
    grains = []
    ctx.outflow = outflow = Outflow([], z_exit=-2 * p.grain_diameter_m)
    ctx.set_particle_count(0)
    snap = GrainSnapshot(O, grains)
    total_mass = float(np.sum(p.grain_density_kg_m3 * math.pi / 6 * diam ** 3))
    top = p.box_height_m + extension
    # overlap bound 0.5 r: at 50 Hz / 3 mm a few grains of a fluidized surface layer are
    # launched at several m/s and overlap ~0.26 r on impact (measured; recorded in the
    # max_overlap_ratio series and reported) -- a real blow-up passes the energy bound too
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=2 * total_mass * (GRAVITY * top + p.reference_velocity_m_s ** 2),
                            max_overlap_ratio=MAX_OVERLAP_OVER_RADIUS,
                            box=((-h - p.panel_overhang_m,) * 2 + (-1.0,),
                                 (h + p.panel_overhang_m,) * 2 + (top + 2 * spacing,)),
                            allowed_below_z=0.0, grain_ids=grains)

    def start_vibration():
        for e in (labelled(v.label) for v in vib):   # by label: the build's engines are stale after a resume
            w = 2 * math.pi * p.frequency_Hz
            axis = int(np.argmax(np.abs(np.array(e.A))))
            wall = e.label.split("_", 1)[1]
            sign = WALL_AXIS[wall][1] * WALL_PHASE[wall]
            fi = [0.0, 0.0, 0.0]
            fi[axis] = -w * O.time - sign * math.pi / 2
            e.fi = tuple(fi)
            e.dead = False

    # ---- recorder ------------------------------------------------------------------------
    def in_box():
        d = snap.get()
        return d[d[:, 2] > 0.0]

    mass_in_silo = samplers.mass_in_silo(outflow, "mass of the grains above the bottom plane (z > 0)")

    def pure_shear_rate(d):
        """γ̇ = ∂v_x/∂x − ∂v_y/∂y from least-squares linear fits (through the box axis) of
        the velocities of the grains ``d`` [1/s]; 0 for fewer than 10 grains."""
        if len(d) < 10:
            return 0.0
        ax = float(np.sum(d[:, 0] * d[:, 3]) / np.sum(d[:, 0] ** 2))
        ay = float(np.sum(d[:, 1] * d[:, 4]) / np.sum(d[:, 1] ** 2))
        return ax - ay

    def wall_shear_rate():
        return pure_shear_rate(in_box())

    def wall_shear_rate_lower_half():
        """The grains of the lower half of the column only (where the column touches the
        walls; a vibrated surface layer can detach)."""
        d = in_box()
        return pure_shear_rate(d[d[:, 2] < 0.5 * float((d[:, 2] + d[:, 7]).max())] if len(d) else d)

    edges = np.linspace(-h, h, PROFILE_BINS + 1)

    def velocity_profile(axis, rows):
        """Mean velocity component ``axis`` of the grains in each of PROFILE_BINS bins of the
        coordinate ``axis`` across the box (NaN in an empty bin) [m/s]."""
        d = rows()
        k = np.clip(np.searchsorted(edges, d[:, axis], side="right") - 1, 0, PROFILE_BINS - 1)
        n = np.bincount(k, minlength=PROFILE_BINS)
        v = np.bincount(k, weights=d[:, 3 + axis], minlength=PROFILE_BINS)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, v / np.maximum(n, 1), np.nan)

    def top_height():
        d = in_box()
        return float((d[:, 2] + d[:, 7]).max()) if len(d) else 0.0

    recorded = {
        "mass_in_silo": mass_in_silo,
        "poured_mass": ((lambda: ctx.poured_mass), "kg", "mass poured so far"),
        "discharged_mass": samplers.discharged_mass(outflow, "mass of grains that left through the orifice"),
        "bottom_force": samplers.group_force(bottom_ids,
                                             "contact force on the bottom plate and the orifice lid (x, y, z)"),
        "kinetic_energy": samplers.kinetic_energy(),
        "wall_shear_rate": (wall_shear_rate, "1/s",
                            "dv_x/dx - dv_y/dy of linear fits to the grain velocities (pure shear rate)"),
        "wall_shear_rate_lower_half": (wall_shear_rate_lower_half, "1/s",
                                       "dv_x/dx - dv_y/dy of linear fits to the velocities of the grains in "
                                       "the lower half of the column"),
        "velocity_profile_x": ((lambda: velocity_profile(0, in_box)), "m/s",
                               "mean v_x of the grains in each x-bin across the box (bins: profile_bin_edges)"),
        "velocity_profile_y": ((lambda: velocity_profile(1, in_box)), "m/s",
                               "mean v_y of the grains in each y-bin across the box (bins: profile_bin_edges)"),
        "column_top": (top_height, "m", "highest grain top"),
        "max_overlap_ratio": samplers.max_overlap_ratio(),
    }
    for name, ids in panels.items():
        recorded[f"force_panel_{name}"] = samplers.group_force(ids, f"contact force on panel {name} (x, y, z)")
    if vib:
        recorded["panel_xmin_0_x"] = ((lambda i=panels["xmin_0"][0]: O.bodies[i].state.pos[0]), "m",
                                      "x of one xmin_0 facet centre (wall motion check)")
    ctx.add_samplers(recorded)

    # ---- pour in batches -------------------------------------------------------------------
    if p.vibrating and p.vibrate_during_fill:
        start_vibration()
    pour_end_times, pour_masses = [], []
    for k, batch in enumerate(batches):
        d = snap.get() if grains else np.zeros((0, 8))
        z0 = (float((d[:, 2] + d[:, 7]).max()) if len(d) else 0.0) + 0.5 * spacing
        n_layers = math.ceil(len(batch) / per_layer)
        hi_z = z0 + (n_layers + 1) * spacing
        if hi_z > top:
            raise ValueError(f"n_pour_increments: batch {k} would reach z = {hi_z:.3g} m above the chute top "
                             f"{top:.3g} m; pour in more batches or a longer pour_increment_time_s")
        centres = particles.loose_lattice((-h, -h, z0), (h, h, hi_z), spacing, len(batch), seed=p.seed + k,
                                          jitter=LATTICE_JITTER, max_diameter=float(diam.max()))
        ids = add_spheres(centres, 0.5 * diam[batch], gid)   # material by id: the scene's own after a resume
        grains.extend(ids)
        outflow.add(ids)
        ctx.set_particle_count(len(grains))
        ctx.poured_mass += float(sum(O.bodies[i].state.mass for i in ids))
        snap._iter = -1
        ctx.run_phase(f"pour_{k}", duration_s=p.pour_increment_time_s)
        pour_end_times.append(O.time)
        pour_masses.append(ctx.poured_mass)
    filled = in_box().copy()

    # ---- vibrate (or rest) until the orifice opens -------------------------------------------
    if p.vibrating and not p.vibrate_during_fill:
        start_vibration()
    t_vib = O.time if not p.vibrate_during_fill else 0.0
    ctx.run_phase("vibrate" if p.vibrating else "rest", duration_s=p.orifice_open_time_s - O.time)
    bed_mass = mass_in_silo.fn()
    initial = in_box().copy()

    # ---- discharge -----------------------------------------------------------------------------
    for i in faces["outlet_lid"]:
        O.bodies.erase(i)
    bottom_ids[:] = faces["bottom"]
    outflow.counting = True
    t_open = O.time
    stop = StopRule(outflow, bed_mass_kg=bed_mass, emptied_fraction=EMPTY_FRACTION,
                    blocked_window_s=BLOCKED_WINDOW_S)
    reason = ctx.run_phase("discharge", duration_s=p.max_discharge_time_s, until=stop.until,
                           min_duration_s=0.05)
    blocked = reason == "condition" and stop.reason == "blocked"

    # ---- output ----------------------------------------------------------------------------------
    final = in_box()
    fields = {
        "pour_end_time": io.Series(np.array(pour_end_times), "s", "end time of each pour batch"),
        "pour_end_mass": io.Series(np.array(pour_masses), "kg", "mass poured at the end of each batch"),
        "fill_positions": io.Series(filled[:, :3], "m", "grain centres at the end of the pour"),
        "fill_radii": io.Series(filled[:, 7], "m", "grain radii at the end of the pour"),
        "initial_positions": io.Series(initial[:, :3], "m", "grain centres when the orifice opened"),
        "initial_radii": io.Series(initial[:, 7], "m", "grain radii when the orifice opened"),
        "final_positions": io.Series(final[:, :3].reshape(-1, 3), "m", "centres of grains left at the end"),
        "exit_time": io.Series(np.array(outflow.exit_time), "s", "time each discharged grain left"),
        "profile_bin_edges": io.Series(edges, "m", "edges of the velocity-profile bins across the box (x and y)"),
        "exit_mass": io.Series(np.array(outflow.exit_mass), "kg", "mass of each discharged grain"),
    }
    ctx.finish(fields=fields, attrs=dict(
        outlet_open_time_s=t_open, vibration_start_s=t_vib if p.vibrating else -1.0,
        bed_mass_kg=bed_mass, poured_mass_kg=ctx.poured_mass, n_grains_bed=int(len(initial)),
        blocked=bool(blocked), end_reason=reason, contact_law="linear",
        kn_N_per_m=contact["kn"], ks_N_per_m=contact["ks"], cn_gg_N_s_per_m=contact["cn_gg"],
        cs_gg_N_s_per_m=contact["cs_gg"], critical_timestep_s=p.critical_timestep_s(),
        timestep_fraction=p.timestep_fraction, chute_extension_m=extension,
        bottom_plate_area_m2=float(mesh.area("bottom")),
        orifice_area_m2=float(math.pi / 4 * p.orifice_diameter_m ** 2)))


run_scene("vibrating_silo", main)
