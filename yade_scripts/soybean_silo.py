"""soybean_silo — seed 001's conical silo of 4-sphere soybean clumps, with or without a
central decompression tube: fill (``fill_mode`` pour: clumps poured in batches through a
central inlet column at a set mass rate — into the tube's bore for tubular filling —;
lattice: a loose lattice shaped as a central heap, dropped at once), settle, static
state, open the 70 mm outlet, record discharged mass, wall pressure in height bands and
central-slice snapshots (MFI, flow pattern).  Parameters from
``silolib.params.SoybeanSiloParams``; runs alone (``yade_noserver -n -x``) or as a
yade-batch job.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import __main__  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import FrictMat, MatchMaker, PyRunner  # noqa: E402

from analysis import io  # noqa: E402
from silolib import materials, particles  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from silolib.geometry.cylinder import (clip_to_sector, conical_silo, holed_tube, in_sector,  # noqa: E402
                                       mesh_ring_edges, mirror_planes, point_in_silo)
from silolib.params.soybean_silo import POUR_GAP_FRACTION  # noqa: E402
from silolib.pouring import hertz_impact_overlap, inlet_column_height, place_clumps_in_column  # noqa: E402
from yade_scripts.common import samplers  # noqa: E402
from yade_scripts.common.engines import Outflow, add_mesh, bodies_in_scene, engine_list, labelled  # noqa: E402
from yade_scripts.common.runner import BlowUpGuard, run_scene  # noqa: E402
from yade_scripts.common.stopping import StopRule  # noqa: E402
from analysis.soybean_silo import RestWindow  # noqa: E402

GSTS_INTERVAL = 10           # steps between two time-step updates
LATTICE_GAP = 1.03           # lattice spacing / largest clump dimension
RING_ACCUMULATE_STEPS = 25   # steps between two additions of the ring forces (each record is their mean;
                             # one addition reads ~5 800 facets, ~7 ms: ~1 % of a quick-level run)
CLUMP_DISCRETIZATION = 15    # grid cells per clump size for YADE's union mass/inertia
EMPTY_FRACTION = 0.99        # discharge ends when this fraction of the bed has left
BLOCKED_WINDOW_S = 1.0       # no clump leaving for this long = blocked
LAYER_THICKNESS_M = 0.04     # colour layers of the flow-pattern snapshots (by height at opening)
HEAP_STEEPENING = 1.5        # settled / lattice solid fraction (≈ 0.6 / 0.39): lattice cone slope factor
SLICE_HALF_WIDTH_M = 0.0125  # half of the seed's 25 mm central slice (widened for coarse clumps)
OVERLAP_GUARD_MARGIN = 1.25  # blow-up guard's overlap bound / undamped Hertz overlap of the hardest pour impact
POUR_SETTLE_MIN_S = 0.1      # after the last batch: at least this long before the bed may count as settled
random_rotations = particles.random_rotations


def heap_lattice(p, n, spacing, rng):
    """``n`` clump centres on a jittered cubic lattice inside the silo (and off the
    tube wall), chosen lowest first by z + r tan(θ_heap): the fill's top is a cone
    with its apex on the axis.  θ_heap is steeper than the repose angle by the solid
    fraction ratio settled/lattice, so the settled heap's slope is about the repose
    angle (the settled angle is measured and stored)."""
    d = p.silo_diameter_m
    tan_heap = math.tan(math.radians(p.repose_angle_deg)) * HEAP_STEEPENING
    zmax = 4.0 * p.silo_height_m
    ax_r = np.arange(-0.5 * d + 0.5 * spacing, 0.5 * d, spacing)
    ax_z = np.arange(0.5 * spacing + 0.002, zmax, spacing)
    zz, yy, xx = np.meshgrid(ax_z, ax_r, ax_r, indexing="ij")
    pts = np.c_[xx.ravel(), yy.ravel(), zz.ravel()]
    ok = point_in_silo(pts, d, zmax, p.outlet_diameter_m, p.hopper_angle_deg, margin=0.5 * spacing)
    ok &= in_sector(pts, p.sector_deg, margin=0.5 * spacing)
    rho = np.hypot(pts[:, 0], pts[:, 1])
    if p.tube:
        near_tube = (np.abs(rho - 0.5 * p.tube_diameter_m) < 0.5 * spacing) & \
                    (pts[:, 2] > p.tube_outlet_clearance_m - 0.5 * spacing) & \
                    (pts[:, 2] < p.silo_height_m + 0.5 * spacing)
        ok &= ~near_tube
    pts, rho = pts[ok], rho[ok]
    if len(pts) < n:
        raise ValueError(f"grain_mass_kg: {n} clumps do not fit in a lattice of {spacing:.4g} m "
                         f"(only {len(pts)} places)")
    key = pts[:, 2] + rho * tan_heap + 1e-9 * rng.random(len(pts))
    pts = pts[np.argsort(key)[:n]]
    pts += rng.uniform(-1, 1, pts.shape) * 0.5 * (LATTICE_GAP - 1.0) * spacing / LATTICE_GAP
    return pts


def rolling_stiffness(p, r_member):
    """kr [N m/rad] = 2.25 μ_r² kn R² (Ai et al. 2011, Powder Technol. 206: 269), with the
    Hertz tangent stiffness kn = 2 E* sqrt(R* δ) of two member spheres (R* = r/2) at
    δ = ``rolling_stiffness_overlap`` · r.  YADE's Mindlin kr is a constant."""
    E = materials.young_modulus(p.shear_modulus_Pa, p.poisson)
    e_eff = materials.effective_young(E, p.poisson)
    kn = materials.hertz_mindlin_normal_stiffness_at(p.rolling_stiffness_overlap * r_member,
                                                     0.5 * r_member, e_eff)
    return 2.25 * p.rolling_friction ** 2 * kn * r_member ** 2, kn


def _phase_end(ctx, name):
    return [ph for ph in ctx.phase_log if ph["name"] == name][-1]["t_end_s"]


def wall_contact_diagnostics(O, wall_ids):
    """What the Hertz-Mindlin wall contacts actually hold (read from YADE's interactions at
    the end of the static phase): the friction coefficients tan(phi) the Ip2 gave the
    grain-wall and the grain-grain pairs (distinct values), and per wall contact its
    height, the mobilised friction |F_s| / (tan(phi) F_n) (1 = sliding), F_n [N] and
    tan(phi); the share of wall contacts at the Coulomb limit."""
    wall_tan, grain_tan, rows = set(), set(), []
    for I in O.interactions:
        if not I.isReal:
            continue
        ph = I.phys
        tan_phi = float(ph.tangensOfFrictionAngle)
        if I.id1 in wall_ids or I.id2 in wall_ids:
            wall_tan.add(round(tan_phi, 9))
            fn = ph.normalForce.norm()
            if fn > 0:
                rows.append((I.geom.contactPoint[2], ph.shearForce.norm() / (tan_phi * fn) if tan_phi > 0 else 0.0,
                             fn, tan_phi))
        elif O.bodies[I.id1].isClumpMember and O.bodies[I.id2].isClumpMember:
            grain_tan.add(round(tan_phi, 9))
    arr = np.array(rows, float).reshape(-1, 4)
    return dict(wall_tan=sorted(wall_tan), grain_tan=sorted(grain_tan), mobilisation=arr,
                sliding_fraction=float(np.mean(arr[:, 1] > 0.999)) if len(arr) else float("nan"))


def main(ctx):
    # ---- parameters --------------------------------------------------------------------
    p, run = ctx.params, ctx.run_options
    O = yade.wrapper.Omega()
    rng = np.random.default_rng(p.seed)
    load_start = os.getloadavg()   # the machine is shared: cost numbers need the load beside them

    # ---- clump template ----------------------------------------------------------------
    a, b, c = p.clump_dims_m
    tpl = particles.soybean_clump(a, b, c)
    m_clump = tpl.mass(p.density_kg_m3)
    # a symmetry sector holds its share of the grains (and of the pour rate)
    n_clumps = int(round(p.sector_fraction * p.grain_mass_kg / m_clump))
    r_member = float(tpl.radii[0])

    # ---- materials (Table 1); wall as stiff as the grain (YADE averages G, see docs) ----
    E = materials.young_modulus(p.shear_modulus_Pa, p.poisson)
    E_wall = p.wall_young_Pa if p.wall_young_Pa > 0 else E
    grain_mat = O.materials.append(FrictMat(young=E, poisson=p.poisson, density=p.density_kg_m3,
                                            frictionAngle=math.atan(p.friction_grain), label="grain"))
    wall_mat = O.materials.append(FrictMat(young=E_wall, poisson=p.poisson, density=1000.0,
                                           frictionAngle=math.atan(p.friction_wall), label="wall"))
    sector = p.sector_deg < 360.0
    if sector:   # mirror planes: frictionless, as stiff as the grain, grain-grain restitution
        mirror_mat = O.materials.append(FrictMat(young=E, poisson=p.poisson, density=1000.0,
                                                 frictionAngle=0.0, label="mirror"))

    # ---- geometry -----------------------------------------------------------------------
    spacing = LATTICE_GAP * p.clump_size_m
    pouring = p.fill_mode == "pour"
    if pouring:
        # inlet column on the axis above the rim, refilled every batch period; the walls
        # (and for tubular filling a feed pipe continuing the tube) reach above it
        v_pour = p.pour_speed_m_s
        z_inlet = p.silo_height_m + p.pour_inlet_clearance_m
        column_h = inlet_column_height(v_pour, p.pour_batch_period_s, p.clump_size_m, GRAVITY)
        r_inlet = p.pour_inlet_radius_used_m()
        fill_top = z_inlet + column_h + p.clump_size_m
        centres = np.zeros((0, 3))
    else:
        centres = heap_lattice(p, n_clumps, spacing, rng)
        fill_top = max(p.silo_height_m, float(centres[:, 2].max()) + spacing)
    edges = p.band_edges_m()
    mesh = conical_silo(p.silo_diameter_m, fill_top, p.outlet_diameter_m, p.hopper_angle_deg,
                        band_edges=edges, ring_edges=p.ring_edges_m(), n_segments=48, max_strip_height=0.04,
                        with_outlet_lid=True)
    ring_z = mesh_ring_edges(mesh)   # the rows of facets between the ring edges, bottom first
    if p.tube:
        mesh = mesh + holed_tube(p.tube_diameter_m, p.tube_outlet_clearance_m, p.silo_height_m,
                                 hole_size=p.tube_hole_size_m, hole_rows=p.tube_hole_rows,
                                 hole_columns=p.tube_hole_columns, first_row_z=p.tube_first_row_m,
                                 row_spacing=p.tube_row_spacing_m, n_segments=24)
        if pouring and p.tubular_filling:
            mesh = mesh + holed_tube(p.tube_diameter_m, p.silo_height_m, fill_top,
                                     hole_size=p.tube_hole_size_m, hole_rows=0, hole_columns=0,
                                     first_row_z=p.silo_height_m, row_spacing=p.tube_row_spacing_m,
                                     n_segments=24, group="feed_pipe")
    mesh = clip_to_sector(mesh, p.sector_deg)
    faces = add_mesh(mesh, wall_mat)
    R_box = 0.5 * p.silo_diameter_m + spacing
    if sector:
        faces["mirror"] = add_mesh(mirror_planes(p.sector_deg, R_box, -2.0 * p.clump_size_m - spacing,
                                                 fill_top + spacing), mirror_mat)["all"]
    normals = mesh.normals()
    areas = mesh.face_areas()
    n_bands = len(edges) - 1
    band_area = [float(areas[mesh.groups[f"wall_band_{k}"]].sum()) for k in range(n_bands)]
    # pressure rings: every facet of the wall below pressure_ring_top_m, with its inward
    # normal and the unit vector up the wall's slope (the meridian: +z on the cylinder)
    n_rings = len(ring_z) - 1
    ring_idx = [mesh.groups[f"wall_ring_{k}"] for k in range(n_rings)]
    ring_faces = np.concatenate(ring_idx)
    ring_of_face = np.concatenate([np.full(len(ix), k) for k, ix in enumerate(ring_idx)])
    ring_fid = [faces["all"][i] for i in ring_faces]
    ring_n = normals[ring_faces]
    up = np.array([0.0, 0.0, 1.0]) - ring_n[:, 2:3] * ring_n
    ring_up = up / np.linalg.norm(up, axis=1)[:, None]
    ring_area = np.bincount(ring_of_face, areas[ring_faces], n_rings)
    ring_mid = 0.5 * (ring_z[:-1] + ring_z[1:])
    band_of_ring = np.searchsorted(edges, ring_mid, side="right") - 1   # -1 / n_bands: outside every band

    # ---- grains: clumps at the lattice points (or, pouring, none yet), random orientations
    grains = []
    member_ids = {}

    def add_clumps(member_centres, speed=0.0):
        """Clumps whose member spheres sit at ``member_centres`` (m, 4, 3); returns their ids."""
        new = []
        for mem in member_centres:
            members = [utils.sphere(tuple(map(float, x)), r_member, material=grain_mat) for x in mem]
            cid, mids = O.bodies.appendClumped(members, discretization=CLUMP_DISCRETIZATION)
            if speed:
                O.bodies[cid].state.vel = yade.Vector3(0.0, 0.0, -speed)
            grains.append(cid)
            member_ids[cid] = list(mids)
            new.append(cid)
        return new

    def check_clump_mass(cid):
        m = O.bodies[cid].state.mass
        if abs(m / m_clump - 1) > 0.02:
            raise ValueError(f"clump mass: YADE {m:.4g} kg differs from the template "
                             f"{m_clump:.4g} kg by more than 2 %")
        return m

    if not pouring:
        rots = random_rotations(n_clumps, rng)
        add_clumps(centres[:, None, :] + np.einsum("nij,kj->nki", rots, tpl.relative_positions))
        yade_mass = check_clump_mass(grains[0])
    else:
        yade_mass = m_clump   # checked on the first poured clump
    ctx.set_particle_count(len(grains))

    # ---- engines and time step ------------------------------------------------------------
    kr, kn_ref = rolling_stiffness(p, r_member)
    pairs = [(grain_mat, grain_mat, p.restitution_grain), (grain_mat, wall_mat, p.restitution_wall)]
    if sector:
        pairs.append((grain_mat, mirror_mat, p.restitution_grain))
    en = MatchMaker(matches=pairs)
    es = MatchMaker(matches=list(pairs))
    mindlin = dict(en=en, es=es, krot=kr, ktwist=0.0, eta=p.rolling_friction,
                   includeMoment=p.rolling_friction > 0)
    # pouring starts with no sphere in the scene: YADE would then set a relative verletDist
    # to 0 for good, so it is given in metres (the same fraction of the member radius)
    vd = p.verlet_distance_over_radius
    dt_rayleigh = materials.rayleigh_timestep(r_member, p.density_kg_m3, p.shear_modulus_Pa, p.poisson)
    # Hertz stiffness grows with overlap and two overlapping-member clumps touch through
    # several member pairs at once, so impacts during the fill need a smaller step than
    # the Rayleigh estimate: the step is adapted to the actual contact stiffnesses
    # (GlobalStiffnessTimeStepper) and capped at timestep_fraction x Rayleigh.
    dt_max = p.timestep_fraction * dt_rayleigh
    O.engines = engine_list("hertz_mindlin", gravity=(0, 0, -GRAVITY), hook_period=50,
                            mindlin=mindlin, verlet_dist=vd * r_member if pouring else -vd,
                            timestepper=dict(timestepSafetyCoefficient=p.timestep_safety,
                                             timeStepUpdateInterval=GSTS_INTERVAL, maxDt=dt_max, defaultDt=dt_max))
    O.dt = dt_max
    ctx.outflow = outflow = Outflow(grains, z_exit=-2.0 * p.clump_size_m)
    total_mass = n_clumps * yade_mass
    # the soft grains (G = 1 MPa) overlap much on impact: the guard's bound sits above the
    # undamped Hertz overlap of a clump falling from the inlet onto a resting one (pouring)
    max_overlap = 0.3
    if pouring:
        e_star = materials.effective_young(E, p.poisson)
        v_hit = math.sqrt(v_pour ** 2 + 2 * GRAVITY * z_inlet)
        delta = hertz_impact_overlap(v_hit, 0.5 * m_clump, 0.5 * r_member, e_star)
        max_overlap = max(max_overlap, OVERLAP_GUARD_MARGIN * delta / r_member)
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=2 * total_mass * GRAVITY * (fill_top + 0.1),
                            max_overlap_ratio=max_overlap,
                            box=((-spacing if p.sector_deg <= 90 else -R_box, -spacing if sector else -R_box, -1.0),
                                 (R_box, R_box, fill_top + spacing)),
                            allowed_below_z=0.0, grain_ids=grains)

    # ---- recorder ---------------------------------------------------------------------------
    rings = dict(f=np.zeros((len(ring_fid), 3)), n=0, last=None, keep=False, t=[], fn=[], fs=[])

    def facet_forces_now():
        """Force [N] on every ring facet (F, 3); read component by component (a Vector3
        turned into a numpy row costs 6x more)."""
        forces = O.forces
        return np.array([(v[0], v[1], v[2]) for v in (forces.f(i) for i in ring_fid)]).reshape(-1, 3)

    def ring_sums(f):
        """Per ring [N]: the normal force of the grains on the wall −Σ F·n (n inward) and
        the shear force dragging the wall down its slope −Σ F·u (u up the slope): > 0
        when the wall carries part of the grains' weight."""
        fn = -np.einsum("ij,ij->i", f, ring_n)
        fs = -np.einsum("ij,ij->i", f, ring_up)
        return np.bincount(ring_of_face, fn, n_rings), np.bincount(ring_of_face, fs, n_rings)

    def accumulate_rings():
        """Called every RING_ACCUMULATE_STEPS steps (the scene's PyRunner) from the settle on."""
        try:
            f = facet_forces_now()
            rings["f"] += f
            rings["n"] += 1
            if rings["keep"]:   # static and discharge: every addition is kept (the field's time resolution)
                fn, fs = ring_sums(f)
                rings["t"].append(O.time)
                rings["fn"].append(fn)
                rings["fs"].append(fs)
        except Exception as e:   # stop the run; run_phase re-raises it
            ctx.stop_with(e)

    def ring_normal_force():
        """Mean ring forces since the previous record (the instantaneous ones before the
        accumulation starts); the shear sampler reads the same mean."""
        f = rings["f"] / rings["n"] if rings["n"] else facet_forces_now()
        rings.update(f=np.zeros((len(ring_fid), 3)), n=0, last=ring_sums(f))
        return rings["last"][0]

    def band_pressures():
        """Wall normal pressure [Pa] per band: the band's rings' normal force / band area."""
        fn = rings["last"][0]
        inside = (band_of_ring >= 0) & (band_of_ring < n_bands)
        return np.bincount(band_of_ring[inside], fn[inside], n_bands) / np.array(band_area)

    lid_ids = list(faces["outlet_lid"])

    def lid_force():
        """Downward force [N] of the grains on the closed outlet lid (0 once it is erased)."""
        return float(-sum(O.forces.f(i)[2] for i in lid_ids if O.bodies[i] is not None))

    motion = dict(last=(0.0, 0.0, 0))

    def grain_motion():
        """(translational kinetic energy [J], largest speed [m/s], count) of the grains in the
        scene (their clumps' centres)."""
        ke, vmax, n = 0.0, 0.0, 0
        for _, bd in bodies_in_scene(sorted(outflow.grain_ids), O.bodies):
            v = bd.state.vel
            v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
            ke += 0.5 * bd.state.mass * v2
            vmax = max(vmax, v2)
            n += 1
        motion["last"] = (ke, math.sqrt(vmax), n)
        return motion["last"]

    r_tube = 0.5 * p.tube_diameter_m

    def in_tube_ids():
        """Grains whose centre lies inside the tube (radius, tube bottom to rim)."""
        out = []
        for i, bd in bodies_in_scene(sorted(outflow.grain_ids), O.bodies):
            x = bd.state.pos
            if x[0] * x[0] + x[1] * x[1] < r_tube * r_tube and p.tube_outlet_clearance_m < x[2] < p.silo_height_m:
                out.append(i)
        return out

    slice_half = max(SLICE_HALF_WIDTH_M, 0.75 * p.clump_size_m)
    snaps = dict(t=[], offset=[0], pos=[], vel=[], ids=[], next=0.0)

    def snapshot():
        """Positions and velocities of the clumps in the central slice |y| < slice_half (in a
        sector, 0 <= y < slice_half: the half of the slice next to the mirror plane y = 0,
        whose mirror image is the other half)."""
        if O.time + 1e-12 < snaps["next"]:
            return float(len(snaps["t"]))
        snaps["next"] = O.time + run["snapshot_period_s"]
        for i, bd in bodies_in_scene(sorted(outflow.grain_ids), O.bodies):
            x = bd.state.pos
            if abs(x[1]) < slice_half and x[2] > -0.02:
                v = bd.state.vel
                snaps["pos"].append((x[0], x[1], x[2]))
                snaps["vel"].append((v[0], v[1], v[2]))
                snaps["ids"].append(i)
        snaps["t"].append(O.time)
        snaps["offset"].append(len(snaps["ids"]))
        return float(len(snaps["t"]))

    # ---- central pour: one batch per pour_batch_period_s, placed where no grain overlaps ----
    pour = dict(n=0, mass=0.0, t0=None, t_last=None, batches=0, short_batches=0)
    b_clump = particles.bounding_radius(tpl)
    pour_gap = POUR_GAP_FRACTION * r_member

    def pour_batch():
        """Called by the scene's PyRunner: insert the clumps due at the mass rate that fit
        into the inlet column clear of every grain (and of each other), entering at the
        free-fall speed from pour_drop_height_m."""
        try:
            if pour["n"] >= n_clumps:
                return
            if pour["t0"] is None:
                pour["t0"] = O.time
            due = int(math.floor(p.sector_fraction * p.pour_mass_rate_kg_s
                                 * (O.time - pour["t0"] + p.pour_batch_period_s) / m_clump + 1e-9))
            due = min(due, n_clumps) - pour["n"]
            if due <= 0:
                return
            obs = []
            z_low = z_inlet - b_clump - pour_gap
            for cid in grains:
                bd = O.bodies[cid]
                if bd is None or bd.state.pos[2] < z_low:
                    continue
                for mid in member_ids[cid]:
                    x = O.bodies[mid].state.pos
                    obs.append((x[0], x[1], x[2], r_member))
            _, _, mem = place_clumps_in_column(due, r_inlet, z_inlet, z_inlet + column_h,
                                               tpl.relative_positions, r_member, rng,
                                               obstacles=np.array(obs).reshape(-1, 4), gap=pour_gap,
                                               sector_deg=p.sector_deg)
            pour["batches"] += 1
            if len(mem) < due:
                pour["short_batches"] += 1
            if not len(mem):
                return
            new = add_clumps(mem, speed=v_pour)
            if pour["n"] == 0:
                check_clump_mass(new[0])
            outflow.add(new)
            ctx.set_particle_count(len(outflow.grain_ids))
            pour["n"] += len(new)
            pour["mass"] += float(sum(O.bodies[i].state.mass for i in new))
            pour["t_last"] = O.time
        except Exception as e:   # stop the run; run_phase re-raises it
            ctx.stop_with(e)

    if pouring:
        __main__._soybean_pour = pour_batch
        O.engines = O.engines + [PyRunner(command="_soybean_pour()", virtPeriod=p.pour_batch_period_s,
                                          initRun=True, label="pour")]
    __main__._soybean_rings = accumulate_rings
    O.engines = O.engines + [PyRunner(command="_soybean_rings()", iterPeriod=RING_ACCUMULATE_STEPS,
                                      dead=True, label="rings")]

    samplers_ = {
        "poured_mass": (lambda: pour["mass"] if pouring else total_mass, "kg", "mass of clumps poured in so far"),
        "discharged_mass": samplers.discharged_mass(outflow, "mass of clumps that left through the outlet"),
        "grains_in_silo": samplers.grains_in_silo(outflow, "clumps above the outlet plane"),
        "kinetic_energy": samplers.kinetic_energy(),
        "wall_ring_normal_force": (ring_normal_force, "N", "normal force of the grains on each wall ring "
                                   "(-sum F.n, n inward; mean over the record interval from the settle on)"),
        "wall_ring_shear_force": (lambda: rings["last"][1], "N", "shear force of the grains dragging each wall "
                                  "ring down its slope (-sum F.u, u up the wall; > 0: the wall carries weight)"),
        "wall_pressure": (band_pressures, "Pa", "wall normal pressure per height band (its rings' normal force / "
                          "band area)"),
        "outlet_lid_force": (lid_force, "N", "downward force of the grains on the closed outlet lid"),
        "translational_kinetic_energy": (lambda: grain_motion()[0], "J", "sum of m v^2 / 2 of the clumps"),
        "max_grain_speed": (lambda: motion["last"][1], "m/s", "speed of the fastest clump"),
        "snapshot_count": (snapshot, "1", "central-slice snapshots taken so far"),
    }
    if p.tube:
        samplers_["tube_contents"] = (lambda: float(len(in_tube_ids())), "1", "clumps whose centre is inside the tube")
    ctx.add_samplers(samplers_)

    # changed while phases run (pour, snapshots, RNG of the placements): saved with the checkpoints
    ctx.keep_state(rng=rng, grains=grains, member_ids=member_ids, snaps=snaps, pour=pour, rings=rings)

    def check_bookkeeping(after: str):
        """The clump lists agree, also in a run resumed from checkpoints: every clump listed
        once, as many as the outflow registered and, pouring, as were poured."""
        distinct = len(set(grains))
        poured = pour["n"] if pouring else len(grains)
        if not len(grains) == distinct == outflow.n_created == poured:
            raise RuntimeError(f"soybean bookkeeping after the {after}: {len(grains)} clumps listed ({distinct} "
                               f"distinct), {outflow.n_created} registered with the outflow, {poured} poured "
                               f"(t = {O.time:.6g} s, step {O.iter}{', resumed' if ctx.resumes else ''})")

    # ---- filling: pour (then settle), or the heap-shaped lattice falls and settles -----------
    fill_complete = True
    if pouring:
        t_fill = p.grain_mass_kg / p.pour_mass_rate_kg_s
        ctx.run_phase("fill", duration_s=1.25 * t_fill + 0.5, until=lambda: pour["n"] >= n_clumps)
        check_bookkeeping("fill")
        labelled("pour").dead = True
        fill_complete = pour["n"] >= n_clumps
        if not grains:
            raise ValueError("pour_inlet_radius_m: no clump could be placed in the inlet column")
        if not fill_complete:
            sys.stderr.write(f"[soybean_silo] WARNING: pour incomplete: {pour['n']} of {n_clumps} clumps "
                             f"({pour['mass']:.3g} kg) in {O.time - pour['t0']:.3g} s (inlet blocked?)\n")
    # ---- settle until the bed is at rest (rest_* parameters) for rest_hold_s, or the level's
    # longest settle; the feed pipe of a tubular fill goes once the bed is at rest
    t_fill_end = O.time
    rest = RestWindow(p.rest_ke_per_grain_J, p.rest_max_speed_m_s, p.rest_hold_s)
    ctx.keep_state(rest=rest)   # the settle's until is a closure: its window is kept here

    def at_rest():
        ke, vmax, n = grain_motion()
        return rest.update(O.time, ke / max(n, 1), vmax)

    labelled("rings").dead = False
    settle_max = run["settle_time_s"] if pouring else run["lattice_settle_time_s"]
    settle_reason = ctx.run_phase("settle", duration_s=settle_max,
                                  min_duration_s=POUR_SETTLE_MIN_S if pouring else 0.25, until=at_rest)
    check_bookkeeping("settle")
    static_at_rest_start = settle_reason == "condition"
    settle_time = (rest.onset_s - t_fill_end) if static_at_rest_start else float("nan")
    if not static_at_rest_start:
        ke, vmax, n = grain_motion()
        sys.stderr.write(f"[soybean_silo] WARNING: the bed did not come to rest within {settle_max:g} s of "
                         f"settling: {ke / max(n, 1):.3g} J per clump (bound {p.rest_ke_per_grain_J:g}), fastest "
                         f"{vmax:.3g} m/s (bound {p.rest_max_speed_m_s:g})\n")
    for i in faces.get("feed_pipe", []):
        O.bodies.erase(i)
    n_clumps = len(grains)
    yade_mass = O.bodies[grains[0]].state.mass
    rings["keep"] = True
    ctx.run_phase("static", duration_s=run["static_time_s"])
    check_bookkeeping("static phase")
    static_diag = wall_contact_diagnostics(O, set(ring_fid))
    pos0 = np.array([tuple(O.bodies[i].state.pos) for i in grains])
    mass0 = np.array([O.bodies[i].state.mass for i in grains])
    tube_ids0 = in_tube_ids() if p.tube else []
    bed_mass = float(sum(O.bodies[i].state.mass for i in grains if O.bodies[i].state.pos[2] > 0))
    rho0 = np.hypot(pos0[:, 0], pos0[:, 1])
    # settled heap: highest clump in radial bins -> slope of the free surface
    bins = np.linspace(0.5 * p.tube_diameter_m if p.tube else 0.0, 0.5 * p.silo_diameter_m, 7)
    tops = [pos0[(rho0 >= lo) & (rho0 < hi), 2].max() if np.any((rho0 >= lo) & (rho0 < hi)) else np.nan
            for lo, hi in zip(bins[:-1], bins[1:])]
    rc = 0.5 * (bins[:-1] + bins[1:])
    good = np.isfinite(tops)
    heap_angle = float(math.degrees(math.atan(-np.polyfit(rc[good], np.array(tops)[good], 1)[0]))) \
        if good.sum() >= 2 else float("nan")

    # ---- discharge -----------------------------------------------------------------------------
    for i in faces["outlet_lid"]:
        O.bodies.erase(i)
    outflow.counting = True
    t_open = O.time
    snaps["next"] = O.time   # a snapshot right at the opening
    stop = StopRule(outflow, bed_mass_kg=bed_mass, emptied_fraction=EMPTY_FRACTION,
                    blocked_window_s=BLOCKED_WINDOW_S)
    # a level may end the discharge once a set mass (whole silo) is out: the developed
    # discharge of the reference level (the mass->funnel change at ~2.6 kg)
    target = run.get("discharge_target_mass_kg")
    reached = dict(target=False)
    # the discharge's until is a closure: the stop rule's exit window and the target flag are kept here
    ctx.keep_state(stop=stop, reached=reached)

    def discharge_over():
        if stop.until():
            return True
        if target is not None and outflow.mass / p.sector_fraction >= target:
            reached["target"] = True
            return True
        return False

    reason = ctx.run_phase("discharge", duration_s=run["max_discharge_time_s"], until=discharge_over,
                           min_duration_s=0.05)
    blocked = bool(reason == "condition" and stop.reason == "blocked")
    end_reason = "target mass" if reached["target"] else (stop.reason if reason == "condition" else reason)

    # ---- output -----------------------------------------------------------------------------------
    id_index = {g: k for k, g in enumerate(grains)}
    # the scene's own list, not the outflow's: the grain-balance test counts them independently
    remaining = [i for i in grains if O.bodies[i] is not None]   # in the silo or falling below the outlet
    snap_ids = np.array(snaps["ids"], int)
    fields = {
        "initial_positions": io.Series(pos0, "m", "clump centres when the outlet opened"),
        "initial_mass": io.Series(mass0, "kg", "clump masses (rows of initial_positions)"),
        "final_positions": io.Series(np.array([tuple(O.bodies[i].state.pos) for i in remaining]).reshape(-1, 3), "m",
                                     "centres of the clumps still in the scene at the end (in the silo, or "
                                     "below the outlet plane and not yet removed)"),
        "final_index": io.Series(np.array([id_index[i] for i in remaining], int), "1",
                                 "row of initial_positions of each final position"),
        "tube_index_at_opening": io.Series(np.array([id_index[i] for i in tube_ids0], int), "1",
                                           "rows of initial_positions of the clumps inside the tube at the opening"),
        "ring_edges": io.Series(ring_z, "m", "edges of the wall's pressure rings (from the outlet plane)"),
        "ring_area": io.Series(ring_area, "m^2", "wall area of each pressure ring (the facets of its row)"),
        "ring_sample_time": io.Series(np.array(rings["t"]), "s", f"time of each ring-force sample (every "
                                      f"{RING_ACCUMULATE_STEPS} steps from the static phase on)"),
        "ring_normal_force_samples": io.Series(np.array(rings["fn"]).reshape(-1, n_rings), "N",
                                               "normal force of the grains on each ring at ring_sample_time"),
        "ring_shear_force_samples": io.Series(np.array(rings["fs"]).reshape(-1, n_rings), "N",
                                              "down-slope shear force of the grains on each ring at ring_sample_time"),
        "wall_contact_mobilisation": io.Series(static_diag["mobilisation"], "1",
                                               "wall contacts at the end of the static phase: |F_s| / (tan(phi) F_n) "
                                               "(1 = sliding), columns z [m], ratio, F_n [N], tan(phi)"),
        "exit_time": io.Series(np.array(outflow.exit_time), "s", "time each discharged clump left"),
        "exit_mass": io.Series(np.array(outflow.exit_mass), "kg", "mass of each discharged clump"),
        "band_edges": io.Series(edges, "m", "edges of the wall-pressure height bands (from the outlet plane)"),
        "band_area": io.Series(np.array(band_area), "m^2", "wall area of each pressure band"),
        "slice_time": io.Series(np.array(snaps["t"]), "s", "time of each central-slice snapshot"),
        "slice_offset": io.Series(np.array(snaps["offset"], int), "1",
                                  "snapshot k holds rows slice_offset[k]:slice_offset[k+1]"),
        "slice_pos": io.Series(np.array(snaps["pos"]).reshape(-1, 3), "m", "centres of the clumps in the slice"),
        "slice_vel": io.Series(np.array(snaps["vel"]).reshape(-1, 3), "m/s", "velocities of the clumps in the slice"),
        "slice_index": io.Series(np.array([id_index[i] for i in snap_ids], int), "1",
                                 "row of initial_positions of each slice clump (layer colouring)"),
    }
    ctx.finish(fields=fields, attrs=dict(
        outlet_open_time_s=t_open, bed_mass_kg=bed_mass, n_clumps=n_clumps, n_spheres=4 * n_clumps,
        clump_mass_kg=yade_mass, clump_mass_template_kg=m_clump, member_radius_m=r_member,
        blocked=blocked, end_reason=end_reason, rayleigh_timestep_s=dt_rayleigh,
        settle_start_s=t_fill_end, settle_end_s=float(_phase_end(ctx, "settle")), settle_reason=settle_reason,
        static_at_rest_start=bool(static_at_rest_start), settle_time_s=settle_time,
        rest_onset_s=float(rest.onset_s) if rest.onset_s is not None else float("nan"),
        rest_criterion=dict(ke_per_grain_J=p.rest_ke_per_grain_J, max_speed_m_s=p.rest_max_speed_m_s,
                            hold_s=p.rest_hold_s),
        wall_pair_friction_tan=static_diag["wall_tan"], grain_pair_friction_tan=static_diag["grain_tan"],
        wall_contacts_sliding_fraction=static_diag["sliding_fraction"],
        discharge_target_mass_kg=float(target) if target is not None else float("nan"),
        tube_contents_at_opening=len(tube_ids0), tube_bore_over_grain=p.tube_bore_over_grain,
        tube_hole_over_grain=p.tube_hole_over_grain, tube_passable=bool(p.tube_passable()),
        ring_accumulate_steps=RING_ACCUMULATE_STEPS,
        timestep_fraction=p.timestep_fraction, rolling_stiffness_N_m=kr, kn_reference_N_per_m=kn_ref,
        settled_heap_angle_deg=heap_angle, fill_height_m=fill_top, slice_half_width_m=slice_half,
        layer_thickness_m=LAYER_THICKNESS_M, young_Pa=E, wall_young_Pa=E_wall,
        load_average_start=list(load_start), load_average_end=list(os.getloadavg()),
        fill_mode=p.fill_mode, fill_complete=fill_complete, max_overlap_ratio_bound=max_overlap,
        sector_deg=p.sector_deg, sector_fraction=p.sector_fraction,
        **(dict(poured_mass_kg=pour["mass"], pour_start_s=pour["t0"], pour_last_batch_s=pour["t_last"],
                pour_rate_achieved_kg_s=pour["mass"] / p.sector_fraction   # whole-silo equivalent
                / (pour["t_last"] - pour["t0"] + p.pour_batch_period_s),
                pour_batches=pour["batches"], pour_short_batches=pour["short_batches"],
                pour_inlet_radius_used_m=r_inlet, pour_inlet_z_m=z_inlet, pour_column_height_m=column_h,
                pour_speed_m_s=v_pour, tubular_filling=bool(p.tubular_filling)) if pouring else {})))


run_scene("soybean_silo", main)
