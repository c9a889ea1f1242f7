#!/usr/bin/python3
"""Rewrite README.md's current-results tables from a results folder's summaries.

    /usr/bin/python3 tools/update_readme_results.py OUT

Replaces the text between ``<!-- results:begin -->`` and ``<!-- results:end -->`` with
``analysis.report.readme_tables(OUT, scenarios)``, so README and REPORT.md say the same.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from analysis import io, report  # noqa: E402
from silolib.params import scenarios  # noqa: E402

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not os.path.isdir(argv[0]):
        print("error: OUT: give one results folder", file=sys.stderr)
        return 2
    path = os.path.join(io.repo_root(), "README.md")
    text = open(path).read()
    if text.count(BEGIN) != 1 or text.count(END) != 1:
        print(f"error: README.md: needs one {BEGIN} and one {END} marker", file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    new = head + BEGIN + "\n" + report.readme_tables(os.path.abspath(argv[0]), scenarios()) + "\n" + END + tail
    with io.atomic_write(path) as tmp, open(tmp, "w") as f:
        f.write(new)
    os.chmod(path, 0o644)
    return 0


if __name__ == "__main__":
    sys.exit(main())
