"""One throughput measurement (run by benchmarks/dem_throughput.py inside YADE).

LAW is a contact law of the engine factory, or
``hertz_mindlin_clumps``: soybean_silo's grains (4-sphere soybean clumps at the seed's
size, Hertz-Mindlin with its rolling moment), N_PARTICLES clumps.  Builds a dense
settled packing of N particles in
a closed slot silo (refused if a grain left the box while settling), keeps it in memory
(``O.saveTmp``) and times N_STEPS from that identical state REPS times for each of (a)
the bare engine list (no PyRunner, no recorder) and (b) the package's engine list with
the run loop's tick (recorder with the pea scene's samplers, blow-up guard, outflow
scan), in a random order (seeded).  Every run starts from the same saved state, so a
packing that keeps compacting or a collider that grows from run to run cannot make
later runs slower; the order is random, so a drift of the machine falls on both sides.
Capillary bridges get their radius back after each load (``reform_liquid_bridges``: it
is not saved).  A package run that the run loop stopped (guard, leak) or that ran fewer
steps is an error, not a fast run.

argv: LAW N_PARTICLES N_STEPS OUT_JSON [REPS [SEED]] (REPS default 5, SEED default 1).
"""
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade.wrapper import (ForceResetter, InsertionSortCollider, NewtonIntegrator, Bo1_Sphere_Aabb,  # noqa: E402
                          Bo1_Facet_Aabb, ViscElMat, ViscElCapMat, FrictMat)

from silolib import materials, particles  # noqa: E402
from silolib.geometry import slot_silo  # noqa: E402
from yade_scripts.common.engines import (Outflow, add_mesh, add_spheres, engine_list,  # noqa: E402
                                         group_force, interaction_loop)
from yade_scripts.common.checkpoint import reform_liquid_bridges  # noqa: E402
from yade_scripts.common.runner import BlowUpGuard, RunContext, engine_times  # noqa: E402


TIMESTEP_FRACTION = 0.2   # time step / critical step (Rayleigh for Hertz, sqrt(m/kn) for linear)
CLUMP_DISCRETIZATION = 15   # as soybean_silo: grid cells per clump size for YADE's union mass and inertia
SOY_MINDLIN = dict(krot=0.0, ktwist=0.0, eta=0.01, includeMoment=True)   # rolling-moment cap as soybean_silo
WIDTH_M, DEPTH_M = 0.12, 0.06   # the slot silo's inner width and depth [m]


def build(law, n):
    O = yade.wrapper.Omega()
    O.reset()
    d = 0.006
    width, depth = WIDTH_M, DEPTH_M
    rho = 1200.0
    m = rho * np.pi / 6 * d ** 3
    kn = 5e4
    clumps = law == "hertz_mindlin_clumps"
    if clumps:      # the seed-size soybean clump: lattice spacing from its largest dimension
        tpl = particles.soybean_clump(6.8e-3, 7.0e-3, 5.8e-3)
        d = max(np.ptp(tpl.relative_positions, axis=0) + 2 * tpl.radii[0])
        m = tpl.mass(rho)
    if law.startswith("hertz_mindlin"):
        mat = FrictMat(young=materials.young_modulus(1.04e6, 0.25), poisson=0.25, density=rho, frictionAngle=0.5)
        wall = FrictMat(young=materials.young_modulus(1.04e6, 0.25), poisson=0.25, density=rho, frictionAngle=0.3)
    else:
        kg, kw = materials.series_material_constants(kn, kn)
        cn = materials.dashpot_from_restitution(0.5, kn, m / 2)
        cg, cw = materials.series_material_constants(cn, cn)
        kw_args = dict(kn=kg, ks=0.8 * kg, cn=cg, cs=0.0, density=rho, frictionAngle=0.5)
        if law == "capillary":
            cap = dict(Capillar=True, Vb=1e-3 * np.pi / 6 * d ** 3, gamma=0.072, theta=0.35,
                       CapillarType="Willett_analytic")
            # dry walls, as in the pea scene: ViscElCap bridges to facets shot grains through
            # the walls (found by the run loop's leak check; the old benchmark timed that run)
            mat, wall = ViscElCapMat(**kw_args, **cap), ViscElMat(**kw_args)
        else:
            mat, wall = ViscElMat(**kw_args), ViscElMat(**kw_args)
    O.materials.append(mat)
    O.materials.append(wall)
    spacing = 1.02 * d
    pts = particles.loose_lattice((0, 0, 0), (width, depth, 10.0), spacing, n, seed=1, jitter=0.5, max_diameter=d)
    # walls well above the lattice: with walls 2 d above it (the first version) grains
    # bounced over them and the "packing" spread over the floor of the scene
    height = pts[:, 2].max() + 20 * d
    mesh = slot_silo(width, depth, height, 0.03, n_bottom_segments=10)
    faces = add_mesh(mesh, wall)
    if clumps:
        rots = particles.random_rotations(n, np.random.default_rng(1))
        grains = []
        r_m = float(tpl.radii[0])
        for c, R in zip(pts, rots):
            members = [yade.utils.sphere(tuple(map(float, c + R @ x)), r_m, material=mat)
                       for x in tpl.relative_positions]
            grains.append(O.bodies.appendClumped(members, discretization=CLUMP_DISCRETIZATION)[0])
        O.dt = TIMESTEP_FRACTION * materials.rayleigh_timestep(r_m, rho, 1.04e6, 0.25)
        return faces, grains, m * n, height
    grains = add_spheres(pts, np.full(n, d / 2), mat)
    if law == "hertz_mindlin":
        O.dt = TIMESTEP_FRACTION * materials.rayleigh_timestep(d / 2, rho, 1.04e6, 0.25)
    else:
        O.dt = TIMESTEP_FRACTION * materials.linear_critical_timestep(m, kn)
    return faces, grains, m * n, height


def factory_law(law):
    """(engine-factory contact law, its Mindlin options) of a benchmark LAW."""
    return ("hertz_mindlin", SOY_MINDLIN) if law == "hertz_mindlin_clumps" else (law, None)


def bare_engines(law):
    name, mindlin = factory_law(law)
    return [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], verletDist=-0.1),
            interaction_loop(name, mindlin=mindlin), NewtonIntegrator(gravity=(0, 0, -9.81), damping=0.0)]


def main():
    law, n, n_steps, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    reps = int(sys.argv[5]) if len(sys.argv) > 5 else 5
    seed = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    if reps < 1:
        raise SystemExit(f"REPS must be >= 1, got {reps}")
    O = yade.wrapper.Omega()
    faces, grains, mass, height = build(law, n)
    O.engines = bare_engines(law)
    O.run(int(0.15 / O.dt), True)  # settle into a dense packing (lid closed)
    outside = [i for i in grains if not (-1e-3 <= O.bodies[i].state.pos[0] <= WIDTH_M + 1e-3
                                          and -1e-3 <= O.bodies[i].state.pos[1] <= DEPTH_M + 1e-3
                                          and 0.0 < O.bodies[i].state.pos[2] < height)]
    if outside:
        raise SystemExit(f"{law}: {len(outside)} grains left the box while settling (first: {outside[0]} at "
                         f"{tuple(O.bodies[outside[0]].state.pos)}) — not a packing to time")

    def timed(label, ctx=None):
        i0 = O.iter
        t0c, t0 = time.process_time(), time.time()
        O.run(n_steps, True)
        r = dict(label=label, cpu_s=time.process_time() - t0c, wall_s=time.time() - t0)
        # the run loop pauses the scene when its tick raised (blow-up guard, leak): a short
        # run would look fast, so it is an error here
        if ctx is not None and ctx.error is not None:
            raise SystemExit(f"{law} {label}: the run loop stopped the run: {ctx.error}")
        if O.iter - i0 != n_steps:
            raise SystemExit(f"{law} {label}: ran {O.iter - i0} of {n_steps} steps")
        return r

    tmp = tempfile.mkdtemp()

    def reform_bridges():
        if law == "capillary":
            loop = [e for e in O.engines if type(e).__name__ == "InteractionLoop"][0]
            reform_liquid_bridges(loop)

    def run_bare():
        O.engines = bare_engines(law)
        reform_bridges()
        O.timingEnabled = True    # as in the package runs, so its cost is on both sides
        r = timed("bare")
        r.update(engine_times(O))
        O.timingEnabled = False
        return r

    def run_package():
        ctx = RunContext("pea_silo", argv=["--level", "smoke", "--out", tmp, "--force"])
        ctx.set_particle_count(n)
        name, mindlin = factory_law(law)
        O.engines = engine_list(name, gravity=(0, 0, -9.81), hook_period=50, mindlin=mindlin)
        reform_bridges()
        O.timingEnabled = True
        ctx.outflow = Outflow(grains, z_exit=-0.05)
        ctx.guard = BlowUpGuard(max_kinetic_energy_J=1e3 * mass * 9.81 * height, box=((-1, -1, -1), (1, 1, 10)),
                                allowed_below_z=0.0, grain_ids=grains)
        samplers = {"kinetic_energy": (lambda: yade.utils.kineticEnergy(), "J", "ke"),
                    "max_overlap_ratio": (lambda: yade.utils.maxOverlapRatio(), "1", "ov")}
        for g in [g for g in faces if g.startswith("bottom_segment_")] + ["wall_left", "wall_right"]:
            samplers["force_" + g] = ((lambda ids=faces[g]: group_force(ids)), "N", g)
        ctx.add_samplers(samplers)
        ctx.settings = type(ctx.settings)(level="smoke", record_period_s=0.01)
        ctx.phase = dict(name="bench", t0=O.time, iter0=O.iter, wall0=time.time(), duration_s=1e9, until=None,
                         min_duration_s=0.0, reason="duration")
        ctx._last_iter = O.iter
        r = timed("package", ctx)
        r.update(engine_times(O))
        O.timingEnabled = False
        return r

    O.saveTmp("settled")
    order = [str(x) for x in np.random.default_rng(seed).permutation(["bare"] * reps + ["package"] * reps)]
    runs = []
    for k, label in enumerate(order):
        O.loadTmp("settled")
        r = run_bare() if label == "bare" else run_package()
        r["order"] = k
        runs.append(r)

    def stats(label):
        w = np.array([r["wall_s"] for r in runs if r["label"] == label])
        k = np.array([r["order"] for r in runs if r["label"] == label], float)
        # drift: wall s per position in the run order (state carried from run to run shows here)
        drift = float(np.polyfit(k, w, 1)[0]) if w.size > 1 else 0.0
        e = np.array([sum(r["engine_time_s"].values()) for r in runs if r["label"] == label])
        return dict(median_engine_s=float(np.median(e)), median_wall_s=float(np.median(w)), min_wall_s=float(w.min()), max_wall_s=float(w.max()),
                    q1_wall_s=float(np.percentile(w, 25)), q3_wall_s=float(np.percentile(w, 75)),
                    drift_wall_s_per_run=drift, n=int(w.size))
    bare, ours = stats("bare"), stats("package")
    hooks = [r["python_hook_time_fraction"] for r in runs if r["label"] == "package"]
    res = dict(law=law, n=n, n_steps=n_steps, threads=O.numThreads, dt=O.dt, reps=reps, seed=seed,
               protocol="identical saved state, random order", order=order,
               n_interactions=len(O.interactions), bare=bare, package=ours, all_runs=runs,
               python_hook_time_fraction=float(np.median(hooks)),
               bare_particle_steps_per_s=n * n_steps / bare["median_wall_s"],
               package_particle_steps_per_s=n * n_steps / ours["median_wall_s"],
               overhead=ours["median_wall_s"] / bare["median_wall_s"] - 1.0,
               # inside YADE's loop only (sum of the engines' execTime): free of the wait latency
               # of O.run(n, True), which rounds short wall times to tens of ms
               overhead_engine_time=ours["median_engine_s"] / bare["median_engine_s"] - 1.0,
               # the overhead's range: best package against worst bare, and the reverse
               overhead_low=ours["min_wall_s"] / bare["max_wall_s"] - 1.0,
               overhead_high=ours["max_wall_s"] / bare["min_wall_s"] - 1.0)
    with open(out, "w") as f:
        json.dump(res, f)


main()
