#!/usr/bin/python3
"""Compare the numbers of two results folders' summary.json files, leaf by leaf.

    /usr/bin/python3 tools/compare_summaries.py OLD_DIR NEW_DIR [--rel 1e-9] [--only NAME ...]

Every number (and string, and bool) reachable in OLD's summary.json must be present
in NEW's at the same path with the same value (numbers within ``--rel``); keys that
only NEW has are listed, not refused (an interface may add keys).  Cost and
bookkeeping keys (CPU time, throughput, figure paths, report text) are skipped: they
are not physics.  Exit status 1 when a value differs or is missing.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from tests.summary_compare import compare_trees  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rel", type=float, default=1e-9)
    ap.add_argument("--only", nargs="+", default=None)
    a = ap.parse_args(argv)
    bad = 0
    names = a.only or sorted(d for d in os.listdir(a.old) if os.path.exists(os.path.join(a.old, d, "summary.json")))
    for s in names:
        with open(os.path.join(a.old, s, "summary.json")) as f:
            old = json.load(f)
        path = os.path.join(a.new, s, "summary.json")
        if not os.path.exists(path):
            print(f"{s}: no summary.json in {a.new}")
            bad += 1
            continue
        with open(path) as f:
            new = json.load(f)
        diffs, added = compare_trees(old, new, a.rel)
        print(f"{s}: {len(diffs)} differing or missing values, {len(added)} new keys")
        for d in diffs[:40]:
            print("   ", d)
        bad += bool(diffs)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
