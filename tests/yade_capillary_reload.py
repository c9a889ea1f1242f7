"""A wet scene small enough that YADE's reload changes nothing else (tests/test_checkpoint.py):
a facet and three grains held by liquid bridges, pulled apart so that bridges stretch.

At each save step: ``O.save``, the run goes on; ``O.load`` of the file, the bridges formed
again (``checkpoint.reform_liquid_bridges``), the same steps again.  Prints one JSON line
per save step: the bridges (stretched, touching) at the save, whether positions and
velocities after the steps are bit for bit those of the run that went on, and whether the
bridge counter (with ``checkpoint.bridge_counter_offsets``) is.

Run: yade_scripts/yade_noserver -n -x tests/yade_capillary_reload.py [SAVE_STEP ...]
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import (ForceResetter, InsertionSortCollider, InteractionLoop, NewtonIntegrator,  # noqa: E402
                          Bo1_Sphere_Aabb, Bo1_Facet_Aabb, Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom,
                          Ip2_ViscElCapMat_ViscElCapMat_ViscElCapPhys, Law2_ScGeom_ViscElCapPhys_Basic,
                          ViscElCapMat)

from silolib import materials  # noqa: E402
from yade_scripts.common import checkpoint  # noqa: E402

O = yade.wrapper.Omega()
STEPS_AFTER = 400
FILE = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"capillary_reload_{os.getpid()}.yade")
TIMESTEP_FRACTION = 0.04   # of sqrt(m/kn)


def build():
    O.reset()
    m = O.materials.append(ViscElCapMat(kn=1e4, ks=5e3, cn=0.05, cs=0.0, density=1000, frictionAngle=0.5,
                                        Capillar=True, Vb=2e-9, gamma=0.072, theta=20,
                                        CapillarType="Willett_numeric"))
    O.bodies.append(utils.facet([(-0.1, -0.1, 0), (0.1, -0.1, 0), (0, 0.1, 0)], material=m, fixed=True))
    for x, v in ((0.0, (0, 0, 0.05)), (0.0099, (0.02, 0, 0.06)), (-0.0099, (-0.01, 0.01, 0.04))):
        b = utils.sphere((x, 0, 0.0049), 0.005, material=m)
        b.state.vel = v
        O.bodies.append(b)
    O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], verletDist=0.001),
                 InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()],
                                 [Ip2_ViscElCapMat_ViscElCapMat_ViscElCapPhys()],
                                 [Law2_ScGeom_ViscElCapPhys_Basic(label="capillaryLaw")]),
                 NewtonIntegrator(gravity=(0, 0, 0))]
    # a stated fraction of the linear critical step sqrt(m/kn) of one grain on its material's spring
    O.dt = TIMESTEP_FRACTION * materials.linear_critical_timestep(1000 * 4 / 3 * 3.141592653589793 * 0.005 ** 3,
                                                                  O.materials[m].kn)


def law():
    return [f for e in O.engines if isinstance(e, InteractionLoop) for f in e.lawDispatcher.functors
            if isinstance(f, Law2_ScGeom_ViscElCapPhys_Basic)][0]


def body_states():
    return [tuple(b.state.pos) + tuple(b.state.vel) + tuple(b.state.angVel) for b in O.bodies]


for save_step in [int(a) for a in sys.argv[1:]] or [35, 44, 52, 60, 90]:
    build()
    O.run(save_step, True)
    bridges = [(i.phys.liqBridgeActive, i.geom.penetrationDepth >= 0) for i in O.interactions if i.isReal]
    counts = dict(NLiqBridg=law().NLiqBridg, VLiqBridg=law().VLiqBridg)
    O.save(FILE)
    O.run(STEPS_AFTER, True)
    went_on, count_went_on = body_states(), law().NLiqBridg
    O.load(FILE)
    info = checkpoint.reform_liquid_bridges([e for e in O.engines if isinstance(e, InteractionLoop)][0])
    offset = checkpoint.bridge_counter_offsets(counts, info, law())
    O.run(STEPS_AFTER, True)
    print("RESULT " + json.dumps(dict(save_step=save_step, stretched=sum(a for a, _ in bridges),
                                      touching=sum(t for _, t in bridges),
                                      reformed=info["bridges_reformed"], not_reformed=info["bridges_not_reformed"],
                                      same_bodies=body_states() == went_on,
                                      same_counter=law().NLiqBridg + offset["NLiqBridg"] == count_went_on)))
    sys.stdout.flush()
os.unlink(FILE)
