"""Parameter sets of every scenario, found by looking, not by a list.

A scenario ``NAME`` is a module ``silolib/params/NAME.py`` that defines one frozen
dataclass (a subclass of :class:`ScenarioParams` with the class attribute
``scenario = "NAME"``) and a ``LEVELS`` dict::

    LEVELS = {"smoke": dict(params={...physics overrides...}, run={...run lengths...}),
              "quick": ..., "reference": ..., "full": ...}

Adding the module is all it takes for the driver, the runner and the analysis to
know the scenario.  Level overrides of physics fields change ``state_id``; ``run``
entries (durations, ``record_period_s``) do not.  A scenario may leave a level out
(``reference`` where no study has chosen its settings yet); asking for it is an error
naming the levels it has.
"""
from __future__ import annotations

import importlib
import inspect
import os
import pkgutil

from .base import LEVELS, RunSettings, ScenarioParams, param  # noqa: F401

_HERE = os.path.dirname(os.path.abspath(__file__))
_NOT_SCENARIOS = {"base"}


def _discover() -> dict:
    """{scenario name: (module, parameter class)} of every module in this folder."""
    found = {}
    for info in sorted(pkgutil.iter_modules([_HERE]), key=lambda i: i.name):
        if info.name in _NOT_SCENARIOS or info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        classes = [c for _, c in inspect.getmembers(mod, inspect.isclass)
                   if issubclass(c, ScenarioParams) and c is not ScenarioParams
                   and c.__module__ == mod.__name__]
        if len(classes) != 1:
            raise ValueError(f"silolib/params/{info.name}.py: defines {len(classes)} ScenarioParams "
                             "subclasses, a scenario module defines exactly one")
        cls = classes[0]
        if cls.scenario != info.name:
            raise ValueError(f"silolib/params/{info.name}.py: {cls.__name__}.scenario is {cls.scenario!r}, "
                             f"it must be the module name {info.name!r}")
        if not isinstance(getattr(mod, "LEVELS", None), dict):
            raise ValueError(f"silolib/params/{info.name}.py: no LEVELS dict")
        bad = [lv for lv in mod.LEVELS if lv not in LEVELS]
        if bad:
            raise ValueError(f"silolib/params/{info.name}.py: LEVELS has unknown level(s) {bad}; "
                             f"levels are {list(LEVELS)}")
        found[info.name] = (mod, cls)
    return found


_REGISTRY = None


def _registry() -> dict:
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = _discover()
    return _REGISTRY


def scenarios() -> list:
    """Names of every scenario of this checkout, sorted."""
    return sorted(_registry())


def scenario_params(name: str):
    """The parameter class and level table of scenario ``name``."""
    reg = _registry()
    if name not in reg:
        raise ValueError(f"scenario: unknown scenario {name!r}; known: {', '.join(sorted(reg))}")
    mod, cls = reg[name]
    return cls, mod.LEVELS


def scenario_levels(name: str) -> list:
    """The levels scenario ``name`` defines, in the order of :data:`LEVELS`."""
    _, levels = scenario_params(name)
    return [lv for lv in LEVELS if lv in levels]


def params_for_level(name: str, level: str, row=None):
    """Parameters of scenario ``name`` at ``level`` (its overrides), updated by a table ``row``."""
    cls, levels = scenario_params(name)
    if level not in levels:
        raise ValueError(f"level: {name} has no level {level!r}; its levels: {scenario_levels(name)}")
    return cls.from_table_row(dict(row or {}), **levels[level]["params"])
