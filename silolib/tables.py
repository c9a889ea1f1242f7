"""Reading yade-batch parameter tables without YADE (same format as
``yade.utils.readParamsFromTable``): ``#`` comments, a header line of column names,
whitespace-separated values, ``=`` repeats the value above; columns starting with
``!`` are environment variables for the job and ``description`` names it.
"""
from __future__ import annotations

import os

#: the parameter tables: ``<scenario>.<level>.table`` (a level's runs),
#: ``<scenario>.sweep.table`` (speed against error), ``<scenario>.<study>.table`` (a study)
TABLES_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "yade_scripts", "tables")


def level_table(scenario: str, level: str) -> str:
    return os.path.join(TABLES_DIR, f"{scenario}.{level}.table")


def sweep_table(scenario: str) -> str:
    return os.path.join(TABLES_DIR, f"{scenario}.sweep.table")


def study_table(scenario: str, study: str) -> str:
    return os.path.join(TABLES_DIR, f"{scenario}.{study}.table")


def read_table(path: str) -> tuple[list[str], list[dict[str, str]], list[int]]:
    """Header, rows (dict column -> string) and their 1-based line numbers."""
    try:
        with open(path) as f:
            lines = f.readlines()
    except OSError as e:
        raise ValueError(f"table: cannot read {path}: {e.strerror}") from None
    header = None
    rows, numbers = [], []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = line.split()
        if header is None:
            header = cells
            if len(set(header)) != len(header):
                raise ValueError(f"table {path}:{lineno}: duplicate column names in {header}")
            continue
        if len(cells) != len(header):
            raise ValueError(f"table {path}:{lineno}: {len(cells)} values for {len(header)} columns")
        row = {}
        for k, v in zip(header, cells):
            if v == "=":
                if not rows:
                    raise ValueError(f"table {path}:{lineno}: '=' in the first row (column {k})")
                v = rows[-1][k]
            row[k] = v
        rows.append(row)
        numbers.append(lineno)
    if header is None or not rows:
        raise ValueError(f"table {path}: empty (no header or no rows)")
    return header, rows, numbers


RUN_COLUMNS = ("description", "level", "sweep_role")   # columns that are not physics parameters

#: roles of the rows of a speed-against-error sweep table (``<scenario>.sweep.table``):
#: ``reference`` (exactly one: the finest setting, errors are measured against it),
#: ``quick`` / ``full`` (at most one each: the row that is that level's setting) and
#: ``variant`` (anything else); a row may hold two roles joined by ``+`` (``full+reference``).
SWEEP_ROLES = ("reference", "quick", "full", "variant")


def sweep_roles(value: str) -> tuple[str, ...]:
    """The roles named by a ``sweep_role`` cell (``+``-separated), checked."""
    roles = tuple(r for r in str(value).split("+") if r)
    bad = [r for r in roles if r not in SWEEP_ROLES]
    if not roles or bad:
        raise ValueError(f"sweep_role: {value!r} is not one of {'|'.join(SWEEP_ROLES)} (joined by '+')")
    return roles


def read_sweep_table(path: str) -> list[dict]:
    """Rows of a sweep table as ``dict(line, params, level, roles, description)``.

    The table needs the run columns ``level``, ``sweep_role`` and ``description``;
    exactly one row has the role ``reference`` and at most one each ``quick`` and
    ``full``.  ``params`` are the physics columns (strings, checked later against the
    scenario's parameter set); ``!`` columns are dropped.
    """
    header, rows, numbers = read_table(path)
    missing = [c for c in ("level", "sweep_role", "description") if c not in header]
    if missing:
        raise ValueError(f"sweep table {path}: missing column(s) {missing} (needs level, sweep_role, description)")
    out = []
    for row, line in zip(rows, numbers):
        try:
            roles = sweep_roles(row["sweep_role"])
        except ValueError as e:
            raise ValueError(f"sweep table {path}:{line}: {e}") from None
        out.append(dict(line=line, level=row["level"], roles=roles, description=row["description"],
                        params={k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}))
    n_ref = sum("reference" in r["roles"] for r in out)
    if n_ref != 1:
        raise ValueError(f"sweep table {path}: needs exactly one row with sweep_role 'reference' "
                         f"(the finest setting errors are measured against), found {n_ref}")
    for role in ("quick", "full"):
        n = sum(role in r["roles"] for r in out)
        if n > 1:
            raise ValueError(f"sweep table {path}: {n} rows with sweep_role {role!r} (at most one)")
    return out


def table_row(path: str, lineno: int) -> tuple[dict[str, str], dict[str, str]]:
    """(parameter columns, run columns) of the row at 1-based ``lineno``.

    ``!`` columns (job environment) are dropped; ``description`` and ``level`` (the
    run level, smoke/quick/full) are returned apart from the physics parameters.
    """
    _, rows, numbers = read_table(path)
    if lineno not in numbers:
        raise ValueError(f"table {path}: no data row at line {lineno}")
    row = rows[numbers.index(lineno)]
    params = {k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}
    run = {k: v for k, v in row.items() if k in RUN_COLUMNS}
    return params, run


def batch_row_from_env(env_value: str) -> tuple[str, int]:
    """Split yade-batch's ``YADE_BATCH=table:line`` into (path, line)."""
    path, sep, line = env_value.rpartition(":")
    if not sep or not line.isdigit():
        raise ValueError(f"YADE_BATCH: expected 'table:line', got {env_value!r}")
    return path, int(line)
