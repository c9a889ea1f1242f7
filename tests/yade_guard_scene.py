"""Tiny YADE scenes with one defect each, for tests/test_reliability.py: the blow-up
guard and the grain balance of ``yade_scripts/common/runner.py`` must catch them.

    yade_scripts/yade_noserver -n -x tests/yade_guard_scene.py MODE OUT

A 0.10 x 0.02 x 0.06 m facet box with a floor apron outside its x = 0.10 m wall; 16
spheres (r = 2.5 mm, linear spring-dashpot, contact kn = 1000 N/m, step 0.2 of
sqrt(m/kn)) built through ``common.engines.engine_list`` and driven by the run loop
(``RunContext`` with the pea_silo smoke parameters, so the run file, if any, is
``OUT/pea_silo/runs/<state_id>.h5``).  MODE:

``ok``           grains roll at 0.5 m/s towards the closed x = 0.10 m wall: completes (control)
``leak``         the same with a gap (lowest 3 diameters) in that wall: grains roll out
``stack``        a column of 6 touching grains on the floor at the normal step (control)
``big_dt``       the same column at 4 x sqrt(m/kn) (unstable explicit integration)
``overlap``      two grains created with centres one radius apart
``lost``         one grain erased behind the bookkeeping's back (not through Outflow)
``unregistered`` grains tracked without ``Outflow.add`` (balance flagged, run kept)
``hole``         the floor ends at x = 0.05 m inside the box, the outlet counted as closed
                 (``Outflow.counting`` False), grains below z = 0 exempt from the box check as
                 in the scenarios: grains falling through must be caught as leaving early

Every step a watcher notes the first grain whose centre is beyond the x = 0.10 m wall
and prints ``FIRST_OUTSIDE iter=N id=I`` so the test can bound the detection delay.
"""
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0])))
sys.path.insert(0, REPO)

import math  # noqa: E402

import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import PyRunner, ViscElMat  # noqa: E402

from silolib.constants import GRAVITY  # noqa: E402
from yade_scripts.common.engines import Outflow, add_spheres, engine_list  # noqa: E402
from yade_scripts.common.runner import BlowUpGuard, RunContext, main_guard  # noqa: E402

L, W, H = 0.10, 0.02, 0.06     # box [m]
R = 2.5e-3                     # grain radius [m]
RHO = 1000.0                   # [kg/m^3]
KN_CONTACT = 1000.0            # [N/m] (material kn = 2 x: series rule)
HOOK_PERIOD = 10               # steps between two run-loop ticks
GUARD_PERIOD = 5               # ticks between two guard checks
MODES = ("ok", "leak", "stack", "big_dt", "overlap", "lost", "unregistered", "hole")


def box_facets(mat, gap_height, floor_end=L + 0.05):
    """Floor up to ``floor_end`` (default: with an apron beyond x = L), walls x = 0,
    y = 0, y = W, and x = L from ``gap_height`` up (0: closed)."""
    O = yade.wrapper.Omega()
    quads = [
        [(0, 0, 0), (floor_end, 0, 0), (floor_end, W, 0), (0, W, 0)],    # floor (+ apron)
        [(0, 0, 0), (0, W, 0), (0, W, H), (0, 0, H)],                    # x = 0
        [(0, 0, 0), (L, 0, 0), (L, 0, H), (0, 0, H)],                    # y = 0
        [(0, W, 0), (L, W, 0), (L, W, H), (0, W, H)],                    # y = W
        [(L, 0, gap_height), (L, W, gap_height), (L, W, H), (L, 0, H)],  # x = L
    ]
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            O.bodies.append(utils.facet(tri, material=mat, fixed=True))


def main():
    mode, out = sys.argv[1], sys.argv[2]
    if mode not in MODES:
        raise ValueError(f"mode: must be one of {MODES}, got {mode!r}")
    ctx = RunContext("pea_silo", argv=["--level", "smoke", "--out", out, "--force"])
    O = yade.wrapper.Omega()
    O.reset()
    m = RHO * 4 / 3 * math.pi * R ** 3
    mat = O.materials.append(ViscElMat(kn=2 * KN_CONTACT, ks=KN_CONTACT, cn=2 * 0.2 * math.sqrt(KN_CONTACT * m),
                                       cs=0.0, density=RHO, frictionAngle=math.atan(0.3)))
    box_facets(mat, 6 * R if mode == "leak" else 0.0, floor_end=0.05 if mode == "hole" else L + 0.05)
    if mode in ("stack", "big_dt"):
        centres = [(0.05, W / 2, R + 2 * R * k) for k in range(6)]
        vel = (0.0, 0.0, 0.0)
    else:
        centres = [(0.02 + 0.0055 * i, 0.005 + 0.01 * j, R) for i in range(8) for j in range(2)]
        vel = (0.5, 0.0, 0.0)
    if mode == "overlap":
        centres[1] = (centres[0][0] + R, centres[0][1], R)   # one radius apart: overlap ratio 1
    grains = add_spheres(centres, [R] * len(centres), mat, allow_overlap=(mode == "overlap"))
    for i in grains:
        O.bodies[i].state.vel = vel
    ctx.set_particle_count(len(grains))
    # the watcher runs every step, before the run loop's tick
    O.engines = engine_list("linear", hook_period=HOOK_PERIOD,
                            pre_hook_engines=[PyRunner(command="_watch()", iterPeriod=1)])
    first = {}

    def watch():
        if first:
            return
        for i in grains:
            b = O.bodies[i]
            if b is not None and b.state.pos[0] > L:
                first.update(iter=O.iter, id=i)
                sys.stderr.write(f"FIRST_OUTSIDE iter={O.iter} id={i} x={b.state.pos[0]:.4g}\n")
                return

    __main__ = sys.modules["__main__"]
    __main__._watch = watch
    O.dt = (4.0 if mode == "big_dt" else 0.2) * math.sqrt(m / KN_CONTACT)
    if mode == "unregistered":
        ctx.outflow = outflow = Outflow([], z_exit=-0.1)
        outflow.grain_ids.update(grains)          # bypasses Outflow.add: created stays 0
    else:
        ctx.outflow = outflow = Outflow(grains, z_exit=-2 * R if mode == "hole" else -0.1)
    outflow.counting = mode != "hole"
    mass = m * len(grains)
    ctx.guard = BlowUpGuard(max_kinetic_energy_J=2 * mass * (GRAVITY * H + 0.5 ** 2),
                            box=((0.0, 0.0, -R), (L, W, H)), allowed_below_z=0.0 if mode == "hole" else -1.0,
                            grain_ids=grains, period=GUARD_PERIOD)
    ctx.add_samplers({"kinetic_energy": (utils.kineticEnergy, "J", "total kinetic energy")})
    ctx.run_phase("roll", duration_s=0.25)
    if mode == "lost":
        O.bodies.erase(grains[3])                 # not through Outflow: the balance must refuse
    ctx.finish(attrs=dict(scene_mode=mode))


main_guard(main)
