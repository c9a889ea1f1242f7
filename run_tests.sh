#!/bin/bash
# Install what is missing, then run the test suite with Debian's Python; keeps pytest's status.
set -u
cd "$(dirname "$0")" || exit 1
./tools/ensure_packages.sh --tests || exit 1
/usr/bin/python3 -m pytest tests "$@"
exit $?
