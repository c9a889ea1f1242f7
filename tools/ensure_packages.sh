#!/bin/bash
# Install the Debian packages this project needs (as root), or print the exact
# command and stop (exit 1) when not root.  Used by run_all.sh and (with --tests)
# run_tests.sh.
# python3-mpmath: extended-precision reference of the fractional solver's tests.
# chromium (tests only): renders REPORT.html in a real browser; python3-vtk9 (tests only):
# VTK's own XML reader checks the ParaView snapshots; python3-pytest-xdist (tests only): the
# test files run on both cores (half the wall time of the suite).
PKGS="yade python3-numpy python3-scipy python3-matplotlib python3-h5py"
if [ "${1:-}" = "--tests" ]; then
  PKGS="$PKGS python3-pytest python3-pytest-xdist python3-mpmath chromium python3-vtk9"
fi
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" != 0 ]; then
  echo "missing Debian packages:$missing" >&2
  echo "run as root:  apt-get update && apt-get install -y$missing" >&2
  exit 1
fi
echo "[setup] installing:$missing" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >&2 && apt-get install -y -qq $missing >&2 || { echo "[setup] apt-get failed" >&2; exit 1; }
