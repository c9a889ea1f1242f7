"""Launching ``benchmarks/mpi_scene.py``: serially (``yade_noserver -jN``) or under
``mpiexec -n N`` inside a private network namespace, at ``nice -n 10``.

The ranks yield their core while they wait (``mpi_yield_when_idle``): right for a shared
machine; on dedicated cluster cores busy polling has the lower latency.

Why the namespace: in MPI mode YADE starts no servers of its own, but OpenMPI's
``mpiexec`` (its PMIx server) listens on 0.0.0.0 and ``::`` for the whole run, and the
ranks' TCP transport listens on 0.0.0.0 unless ``--mca btl self,vader`` is given
(measured with ``ss -ltnp``, see docs/SCALING.md).  ``unshare -rn`` gives the run a
network namespace whose only interface is its own loopback: nothing is reachable
from outside.  Used by ``mpi_features.py`` and ``mpi_scaling.py``.
"""
import json
import os
import shlex
import subprocess
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
LAUNCHER = os.path.join(ROOT, "yade_scripts", "yade_noserver")
SCENE = os.path.join(HERE, "mpi_scene.py")
TIMEOUT_S = 600   # a deadlocked MPI run (ranks busy-waiting in a collective) is killed after this


def scene_command(ranks: int, threads: int, args) -> list:
    """The command line of one run: ``ranks`` = 0 runs YADE without MPI."""
    yade = [LAUNCHER, "-n", f"-j{threads}", "-x", SCENE] + [str(x) for x in args]
    if ranks == 0:
        return ["nice", "-n", "10"] + yade
    # mpi_yield_when_idle: a rank waiting in a collective gives its core away (OpenMPI does
    # so by itself only when it sees more ranks than cores); on this shared 2-core machine
    # -n 2 busy-polling took 37 ms per step against 6 ms for -n 3 (which yields)
    mpi = ["mpiexec", "--allow-run-as-root", "--oversubscribe", "--bind-to", "none",
           "--mca", "btl", "self,vader", "--mca", "mpi_yield_when_idle", "1",
           "-x", "OMP_NUM_THREADS=1", "-n", str(ranks)]
    inner = "ip link set lo up && exec nice -n 10 " + " ".join(shlex.quote(x) for x in mpi + yade)
    return ["unshare", "-rn", "sh", "-c", inner]


def run_scene(ranks: int, threads: int, args, timeout: float = TIMEOUT_S) -> dict:
    """Run once; returns the scene's JSON result plus ``outer_wall_s`` (process start to
    end), ``returncode`` and, on failure, ``error`` (the output's tail) instead of results."""
    fd, out = tempfile.mkstemp(suffix=".json", prefix="mpi_scene_")
    os.close(fd)
    os.unlink(out)
    cmd = scene_command(ranks, threads, list(args) + ["--out", out])
    t0 = time.time()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
        rc, text = r.returncode, r.stdout + r.stderr
    except subprocess.TimeoutExpired as e:
        rc = "timeout"
        text = (e.stdout or b"").decode(errors="replace") + (e.stderr or b"").decode(errors="replace")
    wall = time.time() - t0
    base = dict(command=" ".join(shlex.quote(c) for c in cmd), returncode=rc, outer_wall_s=wall,
                ranks_requested=ranks, threads=threads)
    if rc == 0 and os.path.exists(out):
        with open(out) as f:
            res = json.load(f)
        os.unlink(out)
        res.update(base)
        res["log_tail"] = text[-3000:]
        return res
    base["error"] = text[-6000:]
    return base
