"""Scene construction and the engine-list factory (written once for all scenarios)."""
from __future__ import annotations

import math

import numpy as np
import yade
from yade import _utils, utils
from yade.wrapper import (ForceResetter, InsertionSortCollider, InteractionLoop, GlobalStiffnessTimeStepper,
                          NewtonIntegrator, PyRunner, Bo1_Sphere_Aabb, Bo1_Facet_Aabb,
                          Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom,
                          Ig2_Sphere_Sphere_ScGeom6D, Ig2_Facet_Sphere_ScGeom6D,
                          Ip2_ViscElMat_ViscElMat_ViscElPhys, Law2_ScGeom_ViscElPhys_Basic,
                          Ip2_ViscElCapMat_ViscElCapMat_ViscElCapPhys,
                          Law2_ScGeom_ViscElCapPhys_Basic,
                          Ip2_FrictMat_FrictMat_MindlinPhys, Law2_ScGeom_MindlinPhys_Mindlin,
                          MatchMaker, ViscElMat)

from silolib import materials, particles
from silolib.constants import GRAVITY
from yade_scripts.common.scans import ScanSkipper

CONTACT_LAWS = ("linear", "capillary", "hertz_mindlin")
WALL_DENSITY_KG_M3 = 1000.0   # the walls are fixed facets: their mass is never used


def omega():
    return yade.wrapper.Omega()


def check_contact_law(name: str) -> str:
    if name not in CONTACT_LAWS:
        raise ValueError(f"contact_law: unknown contact law {name!r}; known: {', '.join(CONTACT_LAWS)}")
    return name


def friction_matchmaker(pairs: dict) -> MatchMaker:
    """Per-material-pair friction: ``{(mat_id_a, mat_id_b): mu}`` -> MatchMaker of angles."""
    return MatchMaker(matches=[(a, b, math.atan(mu)) for (a, b), mu in pairs.items()])


def interaction_loop(contact_law: str, *, friction_pairs: dict | None = None,
                     mindlin: dict | None = None) -> InteractionLoop:
    """The InteractionLoop of one contact law.

    linear        : ViscElMat spring-dashpot (kn, cn, ks, cs given on materials;
                    contact value = series combination of the two materials).
    capillary     : the same plus ViscElCap liquid bridges (grains ViscElCapMat);
                    ViscElMat walls keep the dry Ip2 so no pair is left without physics.
    Friction: without ``friction_pairs`` YADE takes min(φ_a, φ_b) of the two
    materials, so a wall rougher than the grains is silently capped at the grain
    friction; give ``friction_pairs={(mat_a, mat_b): mu}`` whenever they differ.
    hertz_mindlin : Hertz-Mindlin with ScGeom6D (needed for rolling moments);
                    ``mindlin`` passes Ip2/Law2 options (en, es, krot, ktwist, eta,
                    includeMoment).
    """
    check_contact_law(contact_law)
    mm = friction_matchmaker(friction_pairs) if friction_pairs else None
    if contact_law == "hertz_mindlin":
        opts = dict(mindlin or {})
        include_moment = bool(opts.pop("includeMoment", False))
        ip2 = Ip2_FrictMat_FrictMat_MindlinPhys(**opts)
        if mm is not None:
            ip2.frictAngle = mm
        return InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Facet_Sphere_ScGeom6D()], [ip2],
                               [Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=include_moment,
                                                                label="contactLaw")])
    geoms = [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()]
    dry = Ip2_ViscElMat_ViscElMat_ViscElPhys()
    if mm is not None:
        dry.frictAngle = mm
    if contact_law == "linear":
        return InteractionLoop(geoms, [dry], [Law2_ScGeom_ViscElPhys_Basic(label="contactLaw")])
    wet = Ip2_ViscElCapMat_ViscElCapMat_ViscElCapPhys()
    if mm is not None:
        wet.frictAngle = friction_matchmaker(friction_pairs)
    return InteractionLoop(geoms, [wet, dry],
                           [Law2_ScGeom_ViscElCapPhys_Basic(label="capillaryLaw"),
                            Law2_ScGeom_ViscElPhys_Basic(label="contactLaw")])


def engine_list(contact_law: str, *, gravity=(0.0, 0.0, -GRAVITY), damping: float = 0.0,
                kinematic_engines=(), hook_period: int = 100,
                friction_pairs=None, mindlin=None, verlet_dist: float = -0.1,
                timestepper: dict | None = None, pre_hook_engines=()):
    """The whole engine list of a scene, in YADE's order.

    ForceResetter, collider, InteractionLoop(contact_law), kinematic wall engines,
    [GlobalStiffnessTimeStepper], NewtonIntegrator(gravity [m/s^2], damping = 0: no
    numerical damping), ``pre_hook_engines``, and one PyRunner every ``hook_period``
    steps calling the run loop's ``tick`` (label ``hooks``), which also removes
    discharged grains (:class:`Outflow`).

    ``timestepper``: keyword arguments of YADE's ``GlobalStiffnessTimeStepper`` (e.g.
    ``timestepSafetyCoefficient``, ``timeStepUpdateInterval``, ``maxDt``, ``defaultDt``);
    given, the stepper (label ``timestepper``) sits after the interaction loop and the
    kinematic engines, just before the integrator: it reads the contact stiffnesses of
    the current step and sets the step the integrator then uses.  ``O.dt`` is still to
    be set by the scene (the step until the stepper's first update).

    ``pre_hook_engines``: engines run every step after the integrator and before the run
    loop's PyRunner (a scene's own per-step watcher).  A scene's PyRunner that must run
    after the run loop's (soybean's pour) is appended to the list by the scene.

    Engines and functors are found by label with :func:`labelled` (never by position).

    YADE's DomainLimiter is not used: deleting a body from it while the main thread
    waits in ``O.wait()`` aborted the process (GIL not held) in this YADE build.
    """
    engines = [ForceResetter(),
               InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], verletDist=verlet_dist),
               interaction_loop(contact_law, friction_pairs=friction_pairs, mindlin=mindlin)]
    engines += list(kinematic_engines)
    if timestepper is not None:
        engines.append(GlobalStiffnessTimeStepper(**dict(timestepper), label="timestepper"))
    engines.append(NewtonIntegrator(gravity=tuple(gravity), damping=damping, label="newton"))
    engines += list(pre_hook_engines)
    engines.append(PyRunner(command="_silo_run.tick()", iterPeriod=int(hook_period), label="hooks"))
    return engines


def labelled(label: str):
    """The engine of the current engine list, or the functor of one of its
    InteractionLoops, whose label is ``label`` (``"newton"``, ``"hooks"``,
    ``"timestepper"``, ``"contactLaw"``, ``"capillaryLaw"``, a wall engine's label);
    ``ValueError`` naming the labels there are when none or several have it."""
    O = omega()
    found, labels = [], []
    for e in O.engines:
        items = [e]
        if isinstance(e, InteractionLoop):
            items += (list(e.geomDispatcher.functors) + list(e.physDispatcher.functors)
                      + list(e.lawDispatcher.functors))
        for x in items:
            if x.label:
                labels.append(x.label)
            if x.label == label:
                found.append(x)
    if len(found) != 1:
        raise ValueError(f"label: {len(found)} engines or functors labelled {label!r} in the engine list "
                         f"(labels: {', '.join(labels) or 'none'})")
    return found[0]


def viscel_materials(grain_grain: dict, grain_wall: dict, *, grain_density_kg_m3: float,
                     friction_grain: float, friction_wall: float, material=ViscElMat, **options):
    """Grain and wall materials (labels ``"grain"``, ``"wall"``) of the linear
    spring-dashpot law whose contacts have the constants ``grain_grain`` and
    ``grain_wall`` (kn [N/m], ks [N/m], cn [N s/m], optional cs [N s/m]; YADE combines
    the two materials' values in series: :func:`silolib.materials.viscel_material_constants`).

    Friction angles atan(μ) of the friction coefficients ``friction_grain`` and
    ``friction_wall`` (YADE's default takes the smaller angle of a pair: give the
    engine list ``friction_pairs`` as well); the wall density is ``WALL_DENSITY_KG_M3``.
    ``material``: ``ViscElMat``, or ``ViscElCapMat`` for liquid bridges; ``options``:
    further keywords given to both (rolling ``mR``, ``mRtype``; the bridges' ``Capillar``,
    ``Vb``, ``gamma``, ``theta``, ``CapillarType``)."""
    grain, wall = materials.viscel_material_constants(grain_grain, grain_wall)
    return (material(**grain, density=grain_density_kg_m3, frictionAngle=math.atan(friction_grain),
                     label="grain", **options),
            material(**wall, density=WALL_DENSITY_KG_M3, frictionAngle=math.atan(friction_wall),
                     label="wall", **options))


def add_mesh(mesh, material, *, groups=None) -> dict:
    """Turn a :class:`silolib.geometry.Mesh` into fixed facets; returns
    ``{group: [body ids]}`` for every group (and ``"all"``)."""
    O = omega()
    ids = []
    for tri in mesh.triangles():
        ids.append(O.bodies.append(utils.facet([tuple(map(float, v)) for v in tri],
                                               material=material, fixed=True, wire=True)))
    ids = np.array(ids, int)
    names = groups if groups is not None else list(mesh.groups)
    out = {name: [int(i) for i in ids[mesh.groups[name]]] for name in names}
    out["all"] = [int(i) for i in ids]
    return out


def add_spheres(centres, radii, material, *, in_plane: bool = False, allow_overlap: bool = False) -> list:
    """Spheres at ``centres`` [m] with ``radii`` [m] (refused when two of them overlap,
    :func:`silolib.particles.check_no_overlap`, unless ``allow_overlap``: the blow-up
    guard's own test creates overlapping grains on purpose); ``in_plane`` blocks the out-of-plane translation (y) and
    the in-plane rotations (x, z) for 2D discs and zeroes the corresponding initial
    velocities (YADE blocks accelerations only)."""
    if not allow_overlap:
        particles.check_no_overlap(centres, radii)
    O = omega()
    ids = []
    for c, r in zip(centres, radii):
        b = utils.sphere(tuple(map(float, c)), float(r), material=material)
        if in_plane:
            b.state.blockedDOFs = "yXZ"
            b.state.vel = yade.Vector3(b.state.vel[0], 0.0, b.state.vel[2])
            b.state.angVel = yade.Vector3(0.0, b.state.angVel[1], 0.0)
        ids.append(O.bodies.append(b))
    return ids


def bodies_in_scene(ids, bodies=None):
    """(id, body) of each of ``ids`` still in the scene, in the order of ``ids`` (an
    erased body reads as None in ``O.bodies``, the current scene's unless ``bodies``)."""
    bodies = omega().bodies if bodies is None else bodies
    for i in ids:
        b = bodies[i]
        if b is not None:
            yield i, b


#: half-width of a box that is unbounded in practice [m]
UNBOUNDED_M = 1e300


def count_inside(lo, hi) -> int:
    """Bodies of the scene of every kind (grains, clump members, facets) whose centre lies
    strictly inside the axis-aligned box ``(lo, hi)`` [m]: one pass in C++ (YADE's
    ``coordsAndDisplacements``), about 70x cheaper than a Python loop over 2 000 bodies."""
    return len(_utils.coordsAndDisplacements(2, (tuple(lo), tuple(hi)))[0])


def count_bodies() -> int:
    """Bodies in the scene (erased ones not counted), in one C++ pass."""
    return len(_utils.coordsAndDisplacements(2)[0])


def group_force(ids) -> np.ndarray:
    """Sum of the contact forces [N] on the bodies ``ids`` (e.g. the facets of one group)."""
    O = omega()
    fx = fy = fz = 0.0
    for i in ids:
        f = O.forces.f(i)
        fx += f[0]; fy += f[1]; fz += f[2]
    return np.array([fx, fy, fz])


class Outflow:
    """Removes grains that fell below ``z_exit`` [m] (through the outlet) and logs each
    exit: time [s], body id, mass [kg], x [m] (which outlet).  Called from the run
    loop's tick (GIL held).
    Grains seen below the outlet plane ``z_outlet`` are remembered in
    ``passed_outlet_plane`` (with the time of the first sighting in ``cross_time`` once
    counting): the blow-up guard does not count them as escaped (a wet
    grain can be pulled back up outside the walls after leaving through the outlet)."""

    def __init__(self, grain_ids, z_exit: float, z_outlet: float = 0.0):
        self.grain_ids = set(int(i) for i in grain_ids)
        self.z_exit = float(z_exit)
        self.z_outlet = float(z_outlet)
        if not self.z_exit < self.z_outlet:
            raise ValueError(f"z_exit: {self.z_exit} m must be below the outlet plane z_outlet = {self.z_outlet} m")
        self.passed_outlet_plane = set()   # grains seen below the outlet plane (leaving)
        self.cross_time = {}               # id -> time it was first seen below the outlet plane (counting)
        self.exit_time, self.exit_id, self.exit_mass, self.exit_x = [], [], [], []
        self.counting = False
        self.n_created = len(self.grain_ids)
        self.n_forgotten = 0
        self.n_uncounted_exits = 0   # left before counting started (e.g. during filling)
        # before the outlet opens nothing is expected below its plane: the scan is skipped
        # while no more bodies are there than static ones (counted in C++)
        self.skipper = ScanSkipper()

    def add(self, ids):
        """Track grains created after construction (e.g. poured in increments)."""
        new = set(int(i) for i in ids) - self.grain_ids
        self.grain_ids.update(new)
        self.n_created += len(new)

    def exit_cross_times(self) -> list:
        """Time [s] each discharged grain first crossed the outlet plane (exits are
        counted lower, where the grain is removed; the crossing time removes that fall
        lag), in the order of ``exit_id``; the exit time when no crossing was seen."""
        return [self.cross_time.get(i, t) for i, t in zip(self.exit_id, self.exit_time)]

    def balance(self) -> dict:
        """Grain bookkeeping: created = still in the scene + discharged + removed on
        purpose (``forget``) + left before counting; ``ok`` is False when grains
        vanished otherwise (deleted behind the bookkeeping's back)."""
        O = omega()
        alive = sum(1 for i in self.grain_ids if O.bodies[i] is not None)
        out = dict(created=self.n_created, in_scene=alive, discharged=self.count,
                   removed=self.n_forgotten, left_uncounted=self.n_uncounted_exits)
        out["ok"] = (alive == len(self.grain_ids)
                     and self.n_created == alive + self.count + self.n_forgotten + self.n_uncounted_exits)
        return out

    @property
    def mass(self) -> float:
        return float(sum(self.exit_mass))

    @property
    def count(self) -> int:
        return len(self.exit_id)

    def forget(self, ids):
        """Stop tracking grains removed on purpose (e.g. trimmed to the bed height)."""
        ids = set(int(i) for i in ids) & self.grain_ids
        self.grain_ids.difference_update(ids)
        self.n_forgotten += len(ids)

    def __call__(self, on_early_exit=None):
        """One pass over the tracked grains.  ``on_early_exit(i, pos)``, when given, is
        called (before anything is erased) for a grain below the exit level while the
        outlet is still closed (``counting`` False): the run loop raises there (a leak)."""
        O = omega()
        gone = []
        z_outlet, z_exit, passed = self.z_outlet, self.z_exit, self.passed_outlet_plane
        below = None
        if not self.counting:    # counting: the stream below the outlet is scanned every call
            below = count_inside((-UNBOUNDED_M,) * 3, (UNBOUNDED_M, UNBOUNDED_M, z_outlet))
            if self.skipper.skip(below):
                return
        n_below = 0
        for i, b in bodies_in_scene(self.grain_ids, O.bodies):
            pos = b.state.pos
            z = pos[2]
            if z < z_outlet:
                n_below += 1
                passed.add(i)
                if self.counting and i not in self.cross_time:
                    self.cross_time[i] = O.time
                if z < z_exit:
                    if on_early_exit is not None and not self.counting:
                        on_early_exit(i, pos)
                    gone.append((i, b.state.mass, pos[0]))
        for i, m, x in gone:
            O.bodies.erase(i, True)   # a clump goes with its member spheres
            self.grain_ids.discard(i)
            if self.counting:
                self.exit_time.append(O.time)
                self.exit_id.append(i)
                self.exit_mass.append(m)
                self.exit_x.append(x)
            else:
                self.n_uncounted_exits += 1
        if below is not None:
            if gone:     # erased clumps took their members out of the region: count again next call
                self.skipper.others = None
            else:
                self.skipper.scanned(below, n_below)
