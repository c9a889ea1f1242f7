#!/bin/bash
# Install what is missing, then run the test suite with Debian's Python; keeps pytest's status.
# With pytest-xdist (installed with the test packages) the test files run on as many
# workers as there are cores, at most SILO_TEST_WORKERS (default 2); each file stays on one
# worker (tests/conftest.py). SILO_TEST_WORKERS=0 runs them in this process.
set -u
cd "$(dirname "$0")" || exit 1
./tools/ensure_packages.sh --tests || exit 1
workers=${SILO_TEST_WORKERS:-2}
cores=$(nproc 2>/dev/null || echo 1)
[ "$workers" -gt "$cores" ] && workers=$cores
par=()
if [ "$workers" -gt 1 ] && /usr/bin/python3 -c "import xdist" 2>/dev/null; then
  par=(-n "$workers" --dist loadgroup)
fi
/usr/bin/python3 -m pytest tests "${par[@]}" "$@"
exit $?
