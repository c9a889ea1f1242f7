"""A toy scenario (tests only): a few spheres dropped from rest onto a floor."""
from dataclasses import dataclass

from silolib.params.base import ScenarioParams, param


@dataclass(frozen=True)
class ToyParams(ScenarioParams):
    scenario = "toy"

    n_spheres: int = param(5, "1", "spheres dropped side by side", ge=1, le=50)
    radius_m: float = param(0.01, "m", "sphere radius", gt=0)
    drop_height_m: float = param(0.2, "m", "height of the sphere centres above the floor", gt=0)
    free_fall_time_s: float = param(0.1, "s", "simulated time of the run (shorter than the fall)", gt=0)


LEVELS = {"smoke": dict(params={}, run=dict(record_period_s=0.005))}
