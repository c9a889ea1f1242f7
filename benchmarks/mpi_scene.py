"""One run of the YADE-MPI study (run inside YADE, serially or under ``mpiexec``).

Launched by ``benchmarks/mpi_features.py`` and ``benchmarks/mpi_scaling.py`` through
``benchmarks/mpi_launch.py``; by hand (inside a private network namespace, see
docs/SCALING.md)::

    unshare -rn sh -c 'ip link set lo up && mpiexec --allow-run-as-root --oversubscribe \\
        --bind-to none --mca btl self,vader --mca mpi_yield_when_idle 1 -n 3 \\
        yade_scripts/yade_noserver -n -j1 \\
        -x benchmarks/mpi_scene.py --case viscel --n 800 --steps 2000 --out /tmp/r.json'

Without ``mpiexec`` (or with ``--serial``) the same scene runs with ``O.run``: the
serial reference, and the OpenMP (``-jN``) measurement.

The scene: ``--n`` grains on a loose lattice in a closed slot silo of facets
(``silolib.geometry.slot_silo``, 10 bottom segments, lid on top), falling and settling
for ``--steps`` steps; with ``--discharge`` the outlet lid is erased first and the
grains flow out onto a catch floor (``--load`` a settled packing saved by ``--save``).
Cases (each one feature of our scenes):

* ``viscel`` — spheres, linear ViscEl law of the engine factory (pea, vibrating, 2D);
* ``capillary`` — ViscElCap liquid bridges (pea_silo wet), dry ViscEl walls;
* ``hertz_moment`` — Hertz–Mindlin with ScGeom6D and the rolling moment (soybean law);
* ``clumps`` — 4-sphere soybean clumps with that law, mpy's own bisection;
* ``clumps_grouped`` — the same, each clump's members put in the clump's subdomain;
* ``moving_facets`` — ViscEl spheres on a floor of facets driven up and down by
  HarmonicMotionEngine (20 Hz, 0.5 mm);
* ``timestepper`` — Hertz–Mindlin with GlobalStiffnessTimeStepper (soybean's stepper);
* ``discs_2d`` — in-plane discs (blocked y, x, z rotations) of silo_bottoms_2d;
* ``erase`` — ViscEl, the outlet opens and a PyRunner erases grains below it (Outflow).
* ``bottoms_2d`` — silo_bottoms_2d's flat-bottom silo with ``--n`` of its bidisperse
  discs, its contact constants, friction pairs, time step and settling damping
  (``silolib.params.silo_bottoms_2d``); ``--width`` is ignored (the seed's 0.4 m).

Output (rank 0 only, JSON written to a temporary name and renamed): per rank the
wall and CPU time of the timed steps, step count, simulated time and time step, the
engines' own times (``O.timingEnabled``; for MPI the four PyRunners mpy inserts
around the integrator are the exchange) and mpy's communication timers; the grains'
positions and velocities gathered from their owners after ``--early`` steps and at
the end; the series of the total force on the facets every ``RECORD_PERIOD`` steps.
"""
import argparse
import faulthandler
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade import timing, utils  # noqa: E402
from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter, FrictMat,  # noqa: E402
                          GlobalStiffnessTimeStepper, HarmonicMotionEngine, InsertionSortCollider,
                          NewtonIntegrator, PyRunner, ViscElCapMat, ViscElMat)

from silolib import materials, particles  # noqa: E402
from silolib.geometry import slot_silo  # noqa: E402
from yade_scripts.common.engines import add_mesh, add_spheres, interaction_loop  # noqa: E402

CASES = ("viscel", "capillary", "hertz_moment", "clumps", "clumps_grouped", "moving_facets",
         "timestepper", "discs_2d", "erase", "bottoms_2d")
GRAIN_D_M = 0.006            # sphere diameter [m] (the throughput benchmark's)
DENSITY = 1200.0             # [kg/m^3]
KN_CONTACT = 5e4             # linear grain-grain contact stiffness [N/m]
RESTITUTION = 0.5
SHEAR_MODULUS = 1.04e6       # Hertz–Mindlin grains [Pa] (soybean seed)
POISSON = 0.25
ROLLING_FRICTION = 0.01      # soybean's eta
TIMESTEP_FRACTION = 0.2      # of sqrt(m/kn) (linear) or of the Rayleigh step (Hertz)
SILO_DEPTH_M = 0.06          # slot silo depth (y) [m]; width from --width
OUTLET_M = 0.03
CLUMP_DISCRETIZATION = 15    # as soybean_silo
VIBRATION_HZ, VIBRATION_AMPLITUDE_M = 20.0, 5e-4
VERLET_OVER_RADIUS = 0.1     # collider's Verlet distance / smallest sphere radius (our scenes' value)
TIMESTEPPER_CAP = 5.0        # timestepper case: maxDt / the Rayleigh-based step
RECORD_PERIOD = 20           # steps between two samples of the total facet force
ERASE_BELOW_OVER_D = 0.5     # erase case: grains this many diameters below the outlet plane are erased
CATCH_DROP_M = 0.05          # catch floor below the outlet plane in discharge runs [m]


def parse(argv):
    ap = argparse.ArgumentParser(prog="mpi_scene.py")
    ap.add_argument("--case", choices=CASES, required=True)
    ap.add_argument("--n", type=int, default=800, help="grains (clumps for the clump cases)")
    ap.add_argument("--width", type=float, default=0.12, help="silo width [m]")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps")
    ap.add_argument("--early", type=int, default=20, help="steps after which states are gathered a first time")
    ap.add_argument("--out", required=True)
    ap.add_argument("--serial", action="store_true", help="O.run even under mpiexec -n 1")
    ap.add_argument("--save", help="settle, save the scene to this file (serial) and stop")
    ap.add_argument("--load", help="start from a scene saved with --save")
    ap.add_argument("--discharge", action="store_true", help="erase the outlet lid before the timed steps")
    ap.add_argument("--realloc", type=int, default=0, help="mpy.REALLOCATE_FREQUENCY (0: static split)")
    ap.add_argument("--merge", action="store_true", help="time a mergeScene() at the end")
    ap.add_argument("--perturb", type=float, default=0.0,
                    help="displace the first grain by this many metres in x before the run (chaos yardstick)")
    ap.add_argument("--keep-remote-clumps", action="store_true",
                    help="workaround experiment: mpy's eraseRemote() skips clumps and clump members "
                         "(it aborts in BodyContainer::erase on them); with --case clumps_grouped")
    ap.add_argument("--master-states", action="store_true",
                    help="mpy.MASTER_UPDATE_STATES: the master sends its bodies' states (moved facets) to the workers")
    a = ap.parse_args(argv)
    if a.n <= 0 or a.steps <= 0 or a.early < 0 or a.early >= a.steps:
        ap.error("--n and --steps must be > 0 and 0 <= --early < --steps")
    return a


# ---- scene ------------------------------------------------------------------------------
def build(a):
    """The case's scene on this process; returns the facts the run needs."""
    O = yade.wrapper.Omega()
    case = a.case
    if case == "bottoms_2d":
        return build_bottoms_2d(a)
    d = GRAIN_D_M
    m_sphere = DENSITY * math.pi / 6 * d ** 3
    clumps = case.startswith("clumps")
    hertz = clumps or case in ("hertz_moment", "timestepper")
    two_d = case == "discs_2d"
    if clumps:
        tpl = particles.soybean_clump(6.8e-3, 7.0e-3, 5.8e-3)
        d = float(max(np.ptp(tpl.relative_positions, axis=0) + 2 * tpl.radii[0]))
    if hertz:
        E = materials.young_modulus(SHEAR_MODULUS, POISSON)
        grain = FrictMat(young=E, poisson=POISSON, density=DENSITY, frictionAngle=math.atan(0.5), label="grain")
        wall = FrictMat(young=E, poisson=POISSON, density=DENSITY, frictionAngle=math.atan(0.3), label="wall")
    else:
        kg, _ = materials.series_material_constants(KN_CONTACT, KN_CONTACT)
        cn = materials.dashpot_from_restitution(RESTITUTION, KN_CONTACT, m_sphere / 2)
        cg, _ = materials.series_material_constants(cn, cn)
        common = dict(kn=kg, ks=0.8 * kg, cn=cg, cs=0.0, density=DENSITY, frictionAngle=math.atan(0.5))
        if case == "capillary":
            cap = dict(Capillar=True, Vb=1e-3 * math.pi / 6 * d ** 3, gamma=0.072, theta=20.0,
                       CapillarType="Willett_analytic")
            grain = ViscElCapMat(label="grain", **common, **cap)
        else:
            grain = ViscElMat(label="grain", **common)
        wall = ViscElMat(label="wall", **common)
    O.materials.append(grain)
    O.materials.append(wall)

    spacing = 1.02 * d
    depth = spacing if two_d else SILO_DEPTH_M   # 2D: one lattice row deep, no front and back walls
    lo, hi = (0, 0, 0), (a.width, depth, 50.0)
    pts = particles.loose_lattice(lo, hi, spacing, a.n, seed=1, jitter=0.5, max_diameter=d)
    pts[:, 2] += 0.51 * spacing - pts[:, 2].min()   # lowest layer just above the floor: contacts from the start
    height = float(pts[:, 2].max()) + 3 * d
    mesh = slot_silo(a.width, depth, height, OUTLET_M, n_bottom_segments=10,
                     with_front_back=not two_d, with_top=True)
    faces = add_mesh(mesh, wall)
    catch = []
    if case == "erase" or a.discharge or a.save:
        # a floor below the outlet so that discharged grains stay in a bounded region
        z = -CATCH_DROP_M
        w = a.width
        catch = [O.bodies.append(utils.facet(v, material=wall, fixed=True))
                 for v in (((-w, -w, z), (2 * w, -w, z), (2 * w, 2 * w, z)),
                           ((-w, -w, z), (2 * w, 2 * w, z), (-w, 2 * w, z)))]
    if clumps:
        rots = particles.random_rotations(a.n, np.random.default_rng(1))
        r_m = float(tpl.radii[0])
        grains = []
        for c, R in zip(pts, rots):
            members = [utils.sphere(tuple(map(float, c + R @ x)), r_m, material=grain)
                       for x in tpl.relative_positions]
            grains.append(O.bodies.appendClumped(members, discretization=CLUMP_DISCRETIZATION)[0])
    else:
        if two_d:
            pts[:, 1] = 0.5 * depth
        grains = add_spheres(pts, np.full(a.n, d / 2), grain, in_plane=two_d)
    if hertz:
        r = float(tpl.radii[0]) if clumps else d / 2
        O.dt = TIMESTEP_FRACTION * materials.rayleigh_timestep(r, DENSITY, SHEAR_MODULUS, POISSON)
        e_eff = materials.effective_young(materials.young_modulus(SHEAR_MODULUS, POISSON), POISSON)
        kn_ref = materials.hertz_mindlin_normal_stiffness_at(0.005 * r, 0.5 * r, e_eff)
        mindlin = dict(krot=2.25 * ROLLING_FRICTION ** 2 * kn_ref * r ** 2, ktwist=0.0, eta=ROLLING_FRICTION,
                       includeMoment=case != "timestepper")
        loop = interaction_loop("hertz_mindlin", mindlin=mindlin)
    else:
        O.dt = TIMESTEP_FRACTION * materials.linear_critical_timestep(m_sphere, KN_CONTACT)
        loop = interaction_loop("capillary" if case == "capillary" else "linear")
    # the Verlet distance in metres (0.1 r_min): a relative one (our scenes' -0.1) is
    # resolved against the smallest sphere of the process's own scene, and mpy's master
    # keeps no sphere, so its collider got verletDist = 0 and ran every step, forcing a
    # parallel collision detection on every rank every step (measured: 380 of 380 steps)
    r_min = float(tpl.radii[0]) if clumps else d / 2
    engines = [ForceResetter(),
               InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], verletDist=VERLET_OVER_RADIUS * r_min,
                                     label="collider"),
               loop]
    if case == "moving_facets":
        # the floor (every bottom facet) moves up and down: the bottom layer rests on it, so
        # every step's contacts see the moving facets (side walls moving by 0.5 mm did not
        # reach the grains, 2 mm away, in a first version of this test)
        ids = faces["bottom"] + ([] if (a.discharge or a.save) else faces["outlet_lid"])
        engines.append(HarmonicMotionEngine(ids=ids, A=(0, 0, VIBRATION_AMPLITUDE_M), f=(VIBRATION_HZ,) * 3,
                                            fi=(0, 0, math.pi / 2), label="vibrate_floor"))
    if case == "timestepper":
        # the cap well above the Rayleigh-based step: the stepper, not the cap, sets the
        # step (each process computes it from the contacts it holds)
        engines.append(GlobalStiffnessTimeStepper(timestepSafetyCoefficient=0.5, timeStepUpdateInterval=10,
                                                  maxDt=TIMESTEPPER_CAP * O.dt, defaultDt=O.dt, label="timestepper"))
    engines.append(NewtonIntegrator(gravity=(0, 0, -9.81), damping=0.0, label="newton"))
    engines.append(PyRunner(command="_mpi_study_record()", iterPeriod=RECORD_PERIOD, label="record"))
    if case == "erase":
        engines.append(PyRunner(command="_mpi_study_erase()", iterPeriod=50, label="erase"))
    O.engines = engines
    return dict(grains=[int(i) for i in grains], facets=[int(i) for i in faces["all"]] + catch,
                lid=[int(i) for i in faces["outlet_lid"]], clumps=clumps, height=height,
                box=[a.width, depth, height], grain_size=d)


BOTTOMS_FACET_DEPTH_M = 0.02   # as yade_scripts/silo_bottoms_2d.py FACET_DEPTH_M (that script runs at import)


def build_bottoms_2d(a):
    """silo_bottoms_2d's flat bottom with ``a.n`` discs (small:large as the seed's
    3500:4000), built as yade_scripts/silo_bottoms_2d.py builds it, except the lattice
    (1.02 d_max, so the bed settles in a few thousand steps instead of its 0.7 s)."""
    from silolib.geometry.box import slot_silo_wall_segments
    from silolib.params.silo_bottoms_2d import SiloBottoms2DParams
    from yade_scripts.common.engines import viscel_materials
    O = yade.wrapper.Omega()
    n_small = int(round(a.n * 3500 / 7500))
    p = SiloBottoms2DParams(bottom="flat", n_small=n_small, n_large=a.n - n_small)
    p.check_consistency()
    W, y_mid = p.silo_width_m, 0.5 * BOTTOMS_FACET_DEPTH_M
    diam = particles.bidisperse_diameters(p.diameter_small_m, p.n_small, p.diameter_large_m, p.n_large, seed=p.seed)
    spacing = 1.02 * diam.max()
    pts = particles.loose_lattice((0, y_mid - 0.501 * spacing, 0), (W, y_mid + 0.501 * spacing, 50.0), spacing,
                                  p.n_grains, seed=p.seed, jitter=0.5, max_diameter=float(diam.max()))
    pts[:, 2] += 0.51 * spacing - pts[:, 2].min()
    pts[:, 1] = y_mid
    height = float(pts[:, 2].max()) + 3 * spacing
    mesh, _ = slot_silo_wall_segments(W, BOTTOMS_FACET_DEPTH_M, height, p.outlet_width_m, p.hopper_angle_deg,
                                      p.n_outlets, n_segments=p.n_bottom_segments, with_front_back=False)
    kn_gw, ks_gw = p.wall_contact_stiffness()
    damp = p.contact_damping()
    grain, wall = viscel_materials(dict(kn=p.kn_grain_N_m, ks=p.ks_grain_N_m, cn=damp["cn_grain"]),
                                   dict(kn=kn_gw, ks=ks_gw, cn=min(damp["cn_wall"], 2 * damp["cn_grain"])),
                                   grain_density_kg_m3=p.density_kg_m3, friction_grain=p.friction_grain,
                                   friction_wall=p.friction_wall)
    gid, wid = O.materials.append(grain), O.materials.append(wall)
    faces = add_mesh(mesh, wall)
    z = -CATCH_DROP_M
    catch = [O.bodies.append(utils.facet(v, material=wall, fixed=True))
             for v in (((-W, -W, z), (2 * W, -W, z), (2 * W, 2 * W, z)), ((-W, -W, z), (2 * W, 2 * W, z), (-W, 2 * W, z)))]
    grains = add_spheres(pts, 0.5 * diam, grain, in_plane=True)
    O.dt = p.timestep()
    loop = interaction_loop("linear", friction_pairs={(gid, gid): p.friction_grain, (gid, wid): p.friction_wall})
    O.engines = [ForceResetter(),
                 InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()],
                                       verletDist=VERLET_OVER_RADIUS * 0.5 * p.d_min(), label="collider"),
                 loop,
                 NewtonIntegrator(gravity=(0, 0, -9.81), damping=p.fill_damping if a.save else 0.0, label="newton"),
                 PyRunner(command="_mpi_study_record()", iterPeriod=RECORD_PERIOD, label="record")]
    return dict(grains=[int(i) for i in grains], facets=[int(i) for i in faces["all"]] + catch,
                lid=[int(i) for i in faces["outlet_lid"]], clumps=False, height=height,
                box=[W, BOTTOMS_FACET_DEPTH_M, height], grain_size=float(diam.mean()))


# ---- per-process helpers ----------------------------------------------------------------------
class Study:
    def __init__(self, a, mp):
        self.a, self.mp = a, mp
        self.rank = mp.rank if mp is not None else 0
        self.size = mp.numThreads if mp is not None else 1
        self.parallel = mp is not None and self.size > 1
        self.facets = []
        self.grains = []
        self.force_series = []
        self.erased = []

    def owned(self, b):
        return (not self.parallel) or (b.subdomain == self.rank and not b.isSubdomain)

    def record(self):
        """Total force on the facets (master: the forces gathered from the workers)."""
        if self.rank != 0:
            return
        O = yade.wrapper.Omega()
        f = np.zeros(3)
        for i in self.facets:
            if O.bodies[i] is not None:
                fi = O.forces.f(i)
                f += (fi[0], fi[1], fi[2])
        self.force_series.append([O.iter, O.time] + f.tolist())

    def erase_below(self):
        """Outflow's job: erase grains below the outlet plane.  In parallel every process
        erases the grains it owns with ``O.bodies.erase``, as the package's Outflow would
        (mpy's ``bodyErase`` needs the same ids on every rank, i.e. a gather first: not
        tried)."""
        O = yade.wrapper.Omega()
        gone = [b.id for b in O.bodies if b.id in self._grain_set and self.owned(b)
                and b.state.pos[2] < -ERASE_BELOW_OVER_D * GRAIN_D_M]
        for i in gone:
            O.bodies.erase(i, True)
        self.erased += gone

    def states(self):
        """{id: [x, y, z, vx, vy, vz]} of every grain, gathered on rank 0 from the owners."""
        O = yade.wrapper.Omega()
        local = {}
        for b in O.bodies:
            if b is None or b.id not in self._grain_set or not self.owned(b):
                continue
            p, v = b.state.pos, b.state.vel
            local[b.id] = [p[0], p[1], p[2], v[0], v[1], v[2]]
        if not self.parallel:
            return local
        parts = self.mp.comm.gather(local, root=0)
        if self.rank != 0:
            return None
        out = {}
        for part in parts:
            dup = set(out) & set(part)
            if dup:
                raise RuntimeError(f"grains owned by two subdomains: {sorted(dup)[:5]}")
            out.update(part)
        return out

    def set_grains(self, grains):
        self.grains = grains
        self._grain_set = set(grains)


def engine_times(O):
    """{label or class name: [seconds, calls]} of the engines (O.timingEnabled must be on)."""
    out = {}
    for e in O.engines:
        name = e.label or e.__class__.__name__
        t, c = out.get(name, (0.0, 0))
        out[name] = [t + e.execTime * 1e-9, c + e.execCount]
    return out


def run(a):
    O = yade.wrapper.Omega()
    under_mpi = os.environ.get("OMPI_COMM_WORLD_SIZE") is not None and not a.serial
    mp = None
    if under_mpi:
        from yade import mpy as mp
        mp.COLOR_OUTPUT = False
        mp.DOMAIN_DECOMPOSITION = a.case != "clumps_grouped"
        mp.REALLOCATE_FREQUENCY = a.realloc
        mp.ERASE_REMOTE_MASTER = True
        mp.MERGE_W_INTERACTIONS = False
        mp.YADE_TIMING = False
        mp.TIMEOUT = 120
        mp.MASTER_UPDATE_STATES = a.master_states
        if a.keep_remote_clumps:
            mp.eraseRemote = erase_remote_keeping_clumps
    st = Study(a, mp)
    import __main__
    __main__._mpi_study_record = st.record
    __main__._mpi_study_erase = st.erase_below

    info = None
    if st.rank == 0:
        if a.load:
            O.load(a.load)
            with open(a.load + ".json") as f:
                info = json.load(f)
        else:
            info = build(a)
        if a.load:
            for e in O.engines:
                if e.label == "newton":
                    e.damping = 0.0   # settling damping (bottoms_2d) off for the timed flow
        if a.perturb:
            g = O.bodies[info["grains"][0]]
            g.state.pos = g.state.pos + yade.Vector3(a.perturb, 0, 0)
        if a.discharge or a.case == "erase":
            for i in info["lid"]:
                O.bodies.erase(i)
        if a.case == "clumps_grouped" and st.parallel:
            group_clumps(info["grains"], st.size - 1)
    if st.parallel:
        info = mp.comm.bcast(info, root=0)
    st.facets = [i for i in info["facets"] if i not in set(info["lid"]) or not (a.discharge or a.case == "erase")]
    st.set_grains(info["grains"])

    if a.save:
        t0c, t0 = time.process_time(), time.time()
        O.run(a.steps, True)
        res = dict(saved=a.save, case=a.case, n=a.n, steps=a.steps, cpu_s=time.process_time() - t0c,
                   wall_s=time.time() - t0, time=O.time, n_interactions=len(O.interactions),
                   max_grain_z=max(O.bodies[i].state.pos[2] for i in info["grains"]))
        O.save(a.save)
        with open(a.save + ".json", "w") as f:
            json.dump(info, f)
        with open(a.out + ".tmp", "w") as f:
            json.dump(res, f)
        os.replace(a.out + ".tmp", a.out)
        return

    def advance(n, timed):
        if st.parallel:
            if timed:
                mp.YADE_TIMING = True       # mpirun sets O.timingEnabled from it
                timing.reset()
                mp.timing_comm.clear()
            mp.mpirun(n, st.size, False)
            mp.YADE_TIMING = False
        else:
            if timed:
                O.timingEnabled = True
                timing.reset()
            O.run(n, True)

    # the split (first mpirun) and the early states are outside the timed part
    t_split = time.time()
    advance(a.early, False)
    t_split = time.time() - t_split
    early = st.states()
    t0c, t0 = time.process_time(), time.time()
    advance(a.steps - a.early, True)
    cpu, wall = time.process_time() - t0c, time.time() - t0
    mine = dict(rank=st.rank, wall_s=wall, cpu_s=cpu, split_s=t_split, iter=O.iter, time=O.time, dt=O.dt,
                engines=engine_times(O), n_bodies_local=sum(1 for b in O.bodies if b is not None),
                n_owned=sum(1 for b in O.bodies if b is not None and b.id in st._grain_set and st.owned(b)),
                n_interactions=len(O.interactions), erased=len(st.erased), threads=O.numThreads,
                comm_timers={k: v for k, v in (mp.timing_comm.timings.items() if st.parallel else [])})
    final = st.states()
    merge_s = None
    if st.parallel and a.merge:
        tm = time.time()
        mp.mergeScene()
        merge_s = time.time() - tm
    ranks = mp.comm.gather(mine, root=0) if st.parallel else [mine]
    if st.rank != 0:
        return
    res = dict(case=a.case, n=a.n, steps=a.steps, early_steps=a.early, ranks_total=st.size, parallel=st.parallel,
               discharge=bool(a.discharge), realloc=a.realloc, load=a.load, ranks=ranks, merge_s=merge_s,
               grains=st.grains, box=info["box"], grain_size=info["grain_size"],
               master_states=bool(a.master_states), early=early, final=final, force_series=st.force_series,
               load_average=list(os.getloadavg()))
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(res, f)
    os.replace(tmp, a.out)


def erase_remote_keeping_clumps():
    """mpy.eraseRemote without clumps: the bodies neither owned nor bounded are erased,
    except clumps and their members, which stay as unbounded (non-interacting) copies.
    mpy's own version erases a remote clump and its members one by one, and YADE 2023.02a
    aborts there (BodyContainer::erase: ``Assertion `px != 0' failed``)."""
    from yade import mpy as mp
    O = yade.wrapper.Omega()
    if mp.rank > 0 or mp.ERASE_REMOTE_MASTER:
        for b in O.bodies:
            if b is not None and not b.bounded and b.subdomain != mp.rank and not (b.isClump or b.isClumpMember):
                O.bodies.erase(b.id)


def group_clumps(clump_ids, n_workers):
    """Subdomains 1..n_workers by the clump centres' rank along the longest axis (equal
    counts); each clump's member spheres get the clump's subdomain (mpy's bisection
    places members by their own centres, so a clump can straddle two subdomains)."""
    O = yade.wrapper.Omega()
    pos = np.array([tuple(O.bodies[i].state.pos) for i in clump_ids])
    axis = int(np.argmax(np.ptp(pos, axis=0)))
    order = np.argsort(pos[:, axis], kind="stable")
    for k, idx in enumerate(np.array_split(order, n_workers)):
        for j in idx:
            c = O.bodies[clump_ids[j]]
            c.subdomain = k + 1
            for mid in c.shape.members.keys():
                O.bodies[mid].subdomain = k + 1


def main():
    faulthandler.enable()   # an abort inside YADE prints the Python line that called it
    try:
        run(parse(sys.argv[1:]))
    except BaseException:
        if os.environ.get("OMPI_COMM_WORLD_SIZE") is None:
            raise
        # one rank failing leaves the others waiting (busy) in a collective call forever
        import traceback
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        from mpi4py import MPI
        MPI.COMM_WORLD.Abort(1)


if __name__ == "__main__":
    main()
