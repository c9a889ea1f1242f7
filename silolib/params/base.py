"""Validated, frozen parameter sets (the *state point* of a run) and run settings.

A scenario's physics parameters form one frozen dataclass whose fields carry their
unit, a one-line description and their admissible range in ``metadata``; they are
checked on construction and ``state_id`` hashes them (and only them).  Settings that
do not change the physics (level, output period, output folder) live in
:class:`RunSettings` and do not enter ``state_id``.
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Mapping

#: resolution levels, cheapest first: ``smoke`` (seconds, tests), ``quick`` (the whole
#: ``./run_all.sh``), ``reference`` (the settings that resolve each paper's mechanism,
#: hours; results kept in docs/studies/), ``full`` (the paper's own scale, a cluster)
LEVELS = ("smoke", "quick", "reference", "full")


def param(default, unit: str, doc: str, *, gt=None, ge=None, lt=None, le=None,
          choices=None, legacy_value=None):
    """A dataclass field with a unit, a description and an admissible range.

    ``gt``/``ge``/``lt``/``le`` bound numeric fields; ``choices`` restricts the values.
    ``legacy_value`` is for a parameter added after runs were stored: the value that
    reproduces the earlier physics exactly.  At that value the parameter is left out of
    ``state_id``, so those runs keep their identity; any other value enters the hash as
    usual.  It is pinned to the old physics, not to the default, so a later change of
    the default cannot make two different states share an id.
    """
    return field(default=default, metadata=dict(unit=unit, doc=doc, gt=gt, ge=ge,
                                                 lt=lt, le=le, choices=choices,
                                                 legacy_value=legacy_value))


def _coerce(name: str, kind: type, value: Any):
    """Convert a table string or number to the field's type, with a clear error."""
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in ("true", "1", "yes"):
            return True
        if isinstance(value, str) and value.strip().lower() in ("false", "0", "no"):
            return False
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        raise ValueError(f"{name}: expected a boolean, got {value!r}")
    if kind is int:
        if isinstance(value, bool):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        try:
            as_float = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected an integer, got {value!r}") from None
        if not math.isfinite(as_float) or as_float != int(as_float):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        return int(as_float)
    if kind is float:
        if isinstance(value, bool):
            raise ValueError(f"{name}: expected a number, got {value!r}")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if kind is str:
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {value!r}")
        return value
    return value


_TYPES = {"float": float, "int": int, "str": str, "bool": bool}


def _field_type(f) -> type:
    t = f.type
    if isinstance(t, str):
        return _TYPES.get(t, object)
    return t


@dataclass(frozen=True)
class ScenarioParams:
    """Base class: validation on construction, table-row parsing, stable identity."""

    scenario: ClassVar[str] = "base"

    def __post_init__(self):
        for f in fields(self):
            kind = _field_type(f)
            value = _coerce(f.name, kind, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
            meta = f.metadata
            unit = meta.get("unit", "")
            if kind in (float, int):
                if not math.isfinite(value):
                    raise ValueError(f"{f.name}: must be finite, got {value!r}")
                for key, ok, word in (("gt", lambda v, b: v > b, ">"),
                                      ("ge", lambda v, b: v >= b, ">="),
                                      ("lt", lambda v, b: v < b, "<"),
                                      ("le", lambda v, b: v <= b, "<=")):
                    bound = meta.get(key)
                    if bound is not None and not ok(value, bound):
                        raise ValueError(f"{f.name}: must be {word} {bound} {unit}".rstrip()
                                         + f", got {value!r}")
            choices = meta.get("choices")
            if choices is not None and value not in choices:
                raise ValueError(f"{f.name}: must be one of {list(choices)}, got {value!r}")
        self.check_consistency()

    def check_consistency(self) -> None:
        """Cross-checks between fields (outlet < silo, grains fit, ...); override."""

    # ---- construction from tables and files --------------------------------------
    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def from_table_row(cls, row: Mapping[str, Any], **base: Any):
        """Build from a yade-batch table row; unknown or misspelt keys are refused.

        ``base`` gives defaults (e.g. a level's overrides) that the row may replace.
        """
        names = cls.field_names()
        unknown = [k for k in row if k not in names]
        if unknown:
            hints = []
            for k in unknown:
                close = difflib.get_close_matches(k, names, n=1)
                hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise ValueError(f"{cls.scenario}: unknown parameter(s) {', '.join(hints)}; "
                             f"valid parameters: {', '.join(names)}")
        values = dict(base)
        values.update(row)
        return cls(**values)

    @classmethod
    def from_stored(cls, stored: Mapping[str, Any]):
        """Rebuild the parameters of a stored run (its file's ``params``): a parameter
        added after the run was written is missing there and gets its ``legacy_value``
        (the physics the run had), not its default."""
        values = dict(stored)
        for f in fields(cls):
            legacy = f.metadata.get("legacy_value")
            if f.name not in values and legacy is not None:
                values[f.name] = legacy
        return cls.from_table_row(values)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def identity_values(self) -> dict[str, Any]:
        """The parameters that name the state: all of them, less those at their
        ``legacy_value``.  A scenario whose parameter has no effect in some states (a
        wet-only option of a dry run) drops it here, so that one physics has one id."""
        values = self.as_dict()
        for f in fields(self):
            legacy = f.metadata.get("legacy_value")
            if legacy is not None and values[f.name] == legacy:
                del values[f.name]
        return values

    @property
    def state_id(self) -> str:
        """Stable 16-hex-digit hash of the scenario name and the physics parameters."""
        values = self.identity_values()
        payload = json.dumps({"scenario": self.scenario, **values},
                             sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(payload.encode()).hexdigest()[:16]

    @classmethod
    def describe(cls) -> list[tuple[str, str, str, Any]]:
        """(name, unit, description, default) for every parameter (README tables)."""
        return [(f.name, f.metadata.get("unit", ""), f.metadata.get("doc", ""), f.default)
                for f in fields(cls)]


@dataclass(frozen=True)
class RunSettings:
    """How a run is executed; none of this changes the physics or ``state_id``.

    level : one of :data:`LEVELS`.
    record_period_s : time between two recorder samples [s] (simulated time).
    progress_period_s : wall-clock time between two progress lines [s].
    """

    level: str = "quick"
    record_period_s: float = 0.01
    progress_period_s: float = 10.0

    def __post_init__(self):
        if self.level not in LEVELS:
            raise ValueError(f"level: must be one of {list(LEVELS)}, got {self.level!r}")
        for name in ("record_period_s", "progress_period_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0 s, got {v!r}")
