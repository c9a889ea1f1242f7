"""toy — spheres in free fall above a floor (a test of the spine, not physics)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0]))))

import numpy as np  # noqa: E402
import yade  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import ViscElMat  # noqa: E402

from analysis import io  # noqa: E402
from silolib import materials  # noqa: E402
from silolib.constants import GRAVITY  # noqa: E402
from yade_scripts.common.engines import engine_list  # noqa: E402
from yade_scripts.common.runner import run_scene  # noqa: E402

TIMESTEP_FRACTION = 0.15   # of sqrt(m/kn)


def main(ctx):
    p = ctx.params
    O = yade.wrapper.Omega()
    mat = O.materials.append(ViscElMat(kn=1e4, ks=1e4, cn=0.0, cs=0.0, density=1000.0))
    ids = [O.bodies.append(utils.sphere((3 * p.radius_m * k, 0.0, p.drop_height_m), p.radius_m, material=mat))
           for k in range(p.n_spheres)]
    O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=mat))
    O.engines = engine_list("linear", gravity=(0.0, 0.0, -GRAVITY), hook_period=10)
    # a stated fraction of the linear critical step sqrt(m/kn) of one sphere on its material's spring
    O.dt = TIMESTEP_FRACTION * materials.linear_critical_timestep(O.bodies[ids[0]].state.mass, O.materials[mat].kn)
    ctx.set_particle_count(len(ids))
    ctx.add_samplers({"mean_height": (lambda: float(np.mean([O.bodies[i].state.pos[2] for i in ids])), "m",
                                      "mean height of the sphere centres")})
    ctx.run_phase("fall", duration_s=p.free_fall_time_s)
    ctx.finish(attrs=dict(drop_height_m=p.drop_height_m))


run_scene("toy", main)
