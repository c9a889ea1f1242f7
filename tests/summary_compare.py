"""Leaf-by-leaf comparison of two summary.json trees (used by a test and by
tools/compare_summaries.py)."""
import math

#: keys that are cost or bookkeeping, not physics: skipped wherever they appear
SKIPPED_KEYS = {"cpu_time_s", "particle_steps_per_s", "wall_time_s", "nproc", "host_cores", "figures",
                "report", "source", "level", "n_runs", "headlines", "stored_on", "stored_commit",
                "engine_time_s", "python_hook_time_fraction", "clump_steps_per_s", "sphere_steps_per_s"}


def _leaves(tree, prefix=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            if k in SKIPPED_KEYS:
                continue
            yield from _leaves(v, f"{prefix}/{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, tree


def _same(a, b, rel):
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) \
            or not isinstance(b, (int, float)):
        return a == b
    if math.isnan(a) and math.isnan(b):
        return True
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-300


def compare_trees(old, new, rel=1e-9):
    """(differences, keys only in new): every leaf of ``old`` must be in ``new`` with
    the same value (numbers within ``rel``)."""
    new_leaves = dict(_leaves(new))
    diffs = []
    for path, v in _leaves(old):
        if path not in new_leaves:
            diffs.append(f"{path}: {v!r} missing in new")
        elif not _same(v, new_leaves[path], rel):
            diffs.append(f"{path}: {v!r} -> {new_leaves[path]!r}")
    old_paths = {p for p, _ in _leaves(old)}
    added = [p for p in new_leaves if p not in old_paths]
    return diffs, added
