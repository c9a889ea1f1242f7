"""Throughput of each scenario's scene at 1 and 2 YADE threads on this machine: the
``threads`` study of ``benchmarks/mpi_scaling.py`` (each scene settled once and saved,
then timed at -j1 and -j2 from that state in random order; medians and spread, load
average recorded).  Run it on an otherwise idle machine.

    /usr/bin/python3 benchmarks/threads.py [--reps 3] [--only pea_silo ...] [--json FILE]
"""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

if __name__ == "__main__":
    sys.exit(subprocess.call([sys.executable, os.path.join(HERE, "mpi_scaling.py"), "threads"] + sys.argv[1:]))
