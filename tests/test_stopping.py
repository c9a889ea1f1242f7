"""The stop rule of every discharge (yade_scripts/common/stopping.py) without YADE: a
fake outflow and a fake clock stand for the scene; each criterion is checked on a
known sequence of exits."""
import math

import pytest

from yade_scripts.common import stopping
from yade_scripts.common.stopping import AtRest, StopRule


class FakeOutflow:
    """What the rule reads of an Outflow: the exit count, the discharged mass and the
    grains still tracked."""

    def __init__(self, n_grains, grain_mass=1e-3):
        self.grain_ids = set(range(n_grains))
        self.grain_mass = grain_mass
        self.count = 0

    @property
    def mass(self):
        return self.count * self.grain_mass

    def exit(self, n=1):
        for _ in range(n):
            self.grain_ids.pop()
            self.count += 1


@pytest.fixture
def scene(monkeypatch):
    """A clock (``scene.t`` [s]) and a kinetic energy (``scene.ke`` [J]) the rule reads."""
    class Scene:
        t = 10.0       # the outlet opens at t = 10 s
        ke = 1.0
    monkeypatch.setattr(stopping, "_sim_time", lambda: Scene.t)
    monkeypatch.setattr(stopping, "_kinetic_energy", lambda: Scene.ke)
    return Scene


def step(scene, rule, dt):
    scene.t += dt
    return rule.until()


def test_emptied_at_the_fraction_of_the_bed_mass(scene):
    out = FakeOutflow(100)
    rule = StopRule(out, bed_mass_kg=0.1, emptied_fraction=0.98, blocked_window_s=1.0)
    out.exit(97)
    assert not step(scene, rule, 0.1) and rule.reason is None          # 0.097 kg < 0.098 kg
    out.exit(1)
    assert step(scene, rule, 0.1) and rule.reason == "emptied"           # 0.098 kg
    assert rule.stop_time_s == pytest.approx(10.2) and math.isnan(rule.kinetic_energy_J)


def test_emptied_fraction_one_counts_grains_not_masses(scene):
    # exit masses that do not add up to the bed mass exactly: the rule counts the grains
    out = FakeOutflow(3, grain_mass=0.1)
    rule = StopRule(out, emptied_fraction=1.0)
    out.exit(2)
    assert not step(scene, rule, 0.1)
    out.exit(1)
    assert step(scene, rule, 0.1) and rule.reason == "emptied"


def test_blocked_after_the_window_without_exit(scene):
    out = FakeOutflow(100)
    rule = StopRule(out, bed_mass_kg=0.1, emptied_fraction=0.99, blocked_window_s=0.5)
    assert not step(scene, rule, 0.5)            # exactly the window: not more than it
    out.exit(1)
    assert not step(scene, rule, 0.01)           # an exit at 10.51 s starts the window again
    assert not step(scene, rule, 0.49)
    assert step(scene, rule, 0.02) and rule.reason == "blocked"
    assert rule.last_exit_time_s == pytest.approx(10.51) and rule.stop_time_s == pytest.approx(11.02)


def test_emptied_is_checked_before_blocked(scene):
    out = FakeOutflow(10)
    rule = StopRule(out, bed_mass_kg=0.01, emptied_fraction=0.5, blocked_window_s=0.1)
    out.exit(5)
    scene.t += 5.0                # the exits happened long ago: both criteria hold
    assert rule.until() and rule.reason == "emptied"


def test_at_rest_only_after_its_window_and_named(scene):
    out = FakeOutflow(100)
    names = iter(["jammed"])
    rule = StopRule(out, emptied_fraction=1.0, blocked_window_s=10.0,
                    at_rest=AtRest(1e-9, after_no_exit_s=0.5, name=lambda: next(names)))
    scene.ke = 0.5e-9 * 100                     # below 1e-9 J per tracked grain (100 of them)
    assert not step(scene, rule, 0.4)           # at rest but still inside the window
    out.exit(20)                                # 80 left: the bound is now 8e-8 J
    scene.ke = 0.9e-7
    assert not step(scene, rule, 0.6)           # exits reset the window
    assert not step(scene, rule, 0.6)           # the window passed, 9e-8 J > 8e-8 J: moving
    scene.ke = 7e-8
    assert step(scene, rule, 0.1) and rule.reason == "jammed"
    assert rule.kinetic_energy_J == 7e-8


def test_at_rest_default_name_and_as_a_settling_condition(scene):
    out = FakeOutflow(10)
    rule = StopRule(out, at_rest=AtRest(1e-7))
    scene.ke = 1e-7
    assert step(scene, rule, 0.1) and rule.reason == "at rest"
    settle = AtRest(2e-7, 10)
    scene.ke = 2e-6
    assert not settle()                         # 2e-6 J is the bound itself: not below it
    scene.ke = 1.9e-6
    assert settle() and settle.kinetic_energy_J == 1.9e-6
    with pytest.raises(ValueError, match="n_grains: AtRest used as a phase condition"):
        AtRest(1e-7)()


@pytest.mark.parametrize("kwargs, msg", [
    (dict(), "give at least one of"),
    (dict(emptied_fraction=0.0, bed_mass_kg=1.0), "emptied_fraction: must be in"),
    (dict(emptied_fraction=1.5, bed_mass_kg=1.0), "emptied_fraction: must be in"),
    (dict(emptied_fraction=0.99), "bed_mass_kg: must be a finite number > 0"),
    (dict(emptied_fraction=0.99, bed_mass_kg=float("nan")), "bed_mass_kg"),
    (dict(blocked_window_s=0.0), "blocked_window_s: must be a finite number > 0"),
    (dict(blocked_window_s=float("inf")), "blocked_window_s"),
])
def test_bad_rules_are_refused(scene, kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        StopRule(FakeOutflow(1), **kwargs)


def test_bad_at_rest_is_refused():
    with pytest.raises(ValueError, match="ke_per_grain_J"):
        AtRest(-1.0)
    with pytest.raises(ValueError, match="n_grains"):
        AtRest(1e-7, 2.5)
    with pytest.raises(ValueError, match="after_no_exit_s"):
        AtRest(1e-7, after_no_exit_s=-1.0)
