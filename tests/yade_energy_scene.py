"""Energy budget of YADE's Hertz-Mindlin law (the soybean_silo contact law) on tiny
scenes, without clumps, inflow or outflow: does gravity work = kinetic + elastic +
dissipated close?  Prints one JSON line.

    yade_scripts/yade_noserver -n -x tests/yade_energy_scene.py CASE DT_FRACTION [MOMENT]

CASE ``bounce``: one sphere (r = 3.5 mm) dropped from 50 mm onto a facet floor;
``pile``: 27 spheres dropped as a loose 3x3x3 lattice into a 24 mm square facet box
(sliding and many contacts).  Material as soybean_silo's grains (G = 1e6 Pa, ν = 0.3,
ρ = 1200 kg/m³, μ = 0.5, e_n = e_s = 0.5).  Step = DT_FRACTION x Rayleigh step.
MOMENT = 1 switches on the rolling moment (includeMoment, krot, eta) as soybean does.
Terms: YADE's energy tracker (``gravWork`` < 0 when gravity worked, ``kinetic``) and
the law's own: ``normElastEnergy()``, ``shearEnergy``, ``frictionDissipation``,
``normDampDissip``, ``shearDampDissip`` (calcEnergy=True).  Residual = their sum.
"""
import json
import math
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0])))
sys.path.insert(0, REPO)

import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import FrictMat, MatchMaker  # noqa: E402

from silolib import materials  # noqa: E402
from yade_scripts.common.engines import engine_list, labelled  # noqa: E402

R, RHO, G_SHEAR, NU = 3.5e-3, 1200.0, 1.0e6, 0.3


def main():
    case, frac = sys.argv[1], float(sys.argv[2])
    moment = len(sys.argv) > 3 and sys.argv[3] == "1"
    O = yade.wrapper.Omega()
    O.reset()
    young = 2 * G_SHEAR * (1 + NU)
    mat = O.materials.append(FrictMat(young=young, poisson=NU, density=RHO, frictionAngle=math.atan(0.5)))
    half = 0.012
    walls = [[(-half, -half, 0), (half, -half, 0), (half, half, 0)], [(-half, -half, 0), (half, half, 0), (-half, half, 0)]]
    if case == "pile":
        for (x0, y0), (x1, y1) in ((((-half, -half)), (half, -half)), ((half, -half), (half, half)),
                                   ((half, half), (-half, half)), ((-half, half), (-half, -half))):
            walls += [[(x0, y0, 0), (x1, y1, 0), (x1, y1, 0.06)], [(x0, y0, 0), (x1, y1, 0.06), (x0, y0, 0.06)]]
    for tri in walls:
        O.bodies.append(utils.facet(tri, material=mat, fixed=True))
    if case == "bounce":
        centres = [(0.0, 0.0, 0.05)]
    else:
        s = 2.2 * R
        centres = [(-s + s * i + 1e-4 * k, -s + s * j, 0.01 + s * k) for i in range(3) for j in range(3) for k in range(3)]
    ids = [O.bodies.append(utils.sphere(c, R, material=mat)) for c in centres]
    en = MatchMaker(matches=[(mat, mat, 0.5)])
    es = MatchMaker(matches=[(mat, mat, 0.5)])
    mindlin = dict(en=en, es=es, includeMoment=moment)
    if moment:
        mindlin.update(krot=0.5 * R ** 2 * 1e3, ktwist=0.0, eta=0.3)   # rolling stiffness ~ kn r^2 / 2 (order)
    O.engines = engine_list("hertz_mindlin", hook_period=10 ** 9, mindlin=mindlin)
    law = labelled("contactLaw")
    law.calcEnergy = True
    O.trackEnergy = True
    O.dt = frac * materials.rayleigh_timestep(R, RHO, G_SHEAR, NU)
    n = int(round(1.0 / O.dt))
    O.run(n, True)
    terms = {k: float(v) for k, v in O.energy.items()}
    terms.update(normElast=float(law.normElastEnergy()), shearElast=float(law.shearEnergy),
                 frictionDissip=float(law.frictionDissipation), normDampDissip=float(law.normDampDissip),
                 shearDampDissip=float(law.shearDampDissip))
    residual = sum(terms.values())
    print("ENERGY " + json.dumps(dict(case=case, dt_fraction=frac, moment=moment, n_steps=n, t_s=O.time,
                                      kinetic_now=utils.kineticEnergy(), terms=terms, residual_J=residual,
                                      residual_rel=residual / abs(terms["gravWork"]))))
    sys.stdout.flush()


main()
