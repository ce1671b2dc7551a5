"""phomo-shards: a phomo-study spread over a Ray cluster, slice by slice, then merged.

Each of N slices (phomo-study --shard K/N: the starts at positions K, K + N, ... of the study's
list) is a Ray task that runs phomo-study on whichever node has the cores free; the slices
write into DIR/shard-K-of-N on a filesystem every node shares, and once all have finished
phomo-study --merge takes their rows into DIR (starts.csv, summary.json: what one machine's run
writes, start by start). A slice that dies (a node lost, a kill) is run again by Ray and resumes
from the rows it had written; a slice that fails stops the merge, and the command names it.

Ray, not Slurm: it installs from PyPI into the venv (no daemons, no root, no munge key), a
local instance starts with the command (no --address) on a laptop or one workstation, and the
same command joins a cluster started with `ray start --head` / `ray start --address` on any
set of machines, Slurm allocations included (docs/results.md, the recipe for a cluster).
"""
import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from . import __version__

# environment the slices need as the driver has it (the textures' directory, the renderer's
# threads); PATH and the rest are the node's own
PASSED_ENV = ("PHOMO_ASSETS", "LP_NUM_THREADS", "MESA_GL_VERSION_OVERRIDE")


def find_study(given):
    """The phomo-study to run: --study, $PHOMO_STUDY, or the one on PATH."""
    for c in (given, os.environ.get("PHOMO_STUDY"), shutil.which("phomo-study")):
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return str(Path(c).resolve())
    raise SystemExit("phomo-shards: no phomo-study found (give --study PATH, set PHOMO_STUDY, or put it on PATH)")


def run_slice(study, spec, out, k, n, jobs, extra):
    """One slice, on whichever node Ray chose: phomo-study's exit code and its stderr's tail."""
    cmd = [study, "--spec", spec, "--out", out, "--shard", f"{k}/{n}", "--jobs", str(jobs), *extra]
    res = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    import socket
    return {"slice": k, "returncode": res.returncode, "node": socket.gethostname(), "stderr": res.stderr[-2000:]}


def main(argv=None):
    p = argparse.ArgumentParser(prog="phomo-shards", description=__doc__.splitlines()[0],
                                epilog="Arguments after -- go to every phomo-study (e.g. -- --methods default).")
    p.add_argument("--version", action="version", version=f"phomo-shards {__version__}")
    p.add_argument("--spec", required=True, help="the study (YAML), on the shared filesystem")
    p.add_argument("--out", required=True, help="the result directory, on the shared filesystem")
    p.add_argument("--shards", type=int, required=True, help="slices N (any N >= 1; a slice with no start does nothing)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (and Ray CPUs) per slice (default 1)")
    p.add_argument("--address", default=None,
                   help="a running Ray cluster (HOST:PORT, or 'auto' on one of its nodes); default: a local Ray "
                        "instance on this machine, started and stopped by the command")
    p.add_argument("--cpus", type=int, default=None, help="the local instance's CPUs (default: the machine's)")
    p.add_argument("--study", default=None, help="phomo-study's path, the same on every node (default: "
                                                  "$PHOMO_STUDY, or phomo-study on PATH)")
    p.add_argument("--retries", type=int, default=2, help="times Ray runs a slice again when its node dies (default 2)")
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    a = p.parse_args(argv)
    if a.shards < 1:
        p.error("--shards must be >= 1")
    if a.jobs < 1:
        p.error("--jobs must be >= 1")
    for bad in ("--shard", "--merge", "--out", "--spec", "--jobs", "--trace"):
        if bad in extra:
            p.error(f"{bad} is phomo-shards' own: not after --")
    study = find_study(a.study)
    spec, out = str(Path(a.spec).resolve()), str(Path(a.out).resolve())
    if not Path(spec).is_file():
        p.error(f"--spec: no such file: {spec}")
    Path(out).mkdir(parents=True, exist_ok=True)
    try:
        import ray
    except ImportError:
        raise SystemExit("phomo-shards: Ray is not installed (make setup installs it into .venv; or pip install ray)")
    env = {k: os.environ[k] for k in PASSED_ENV if k in os.environ}
    init = {"runtime_env": {"env_vars": env}, "log_to_driver": False}
    if a.address:
        init["address"] = a.address
    else:
        init.update(num_cpus=a.cpus, include_dashboard=False)
    ray.init(**init)
    try:
        task = ray.remote(num_cpus=a.jobs, max_retries=a.retries)(run_slice)
        pending = [task.remote(study, spec, out, k, a.shards, a.jobs, extra) for k in range(a.shards)]
        failed = []
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for r in ray.get(ready):
                state = "done" if r["returncode"] == 0 else f"FAILED (exit {r['returncode']})"
                print(f"phomo-shards: slice {r['slice']}/{a.shards} on {r['node']}: {state}", file=sys.stderr, flush=True)
                if r["returncode"] != 0:
                    failed.append(r)
    finally:
        ray.shutdown()
    if failed:
        for r in failed:
            print(f"--- slice {r['slice']}: phomo-study's last words\n{r['stderr']}", file=sys.stderr)
        print(f"phomo-shards: {len(failed)} of {a.shards} slices failed: not merged (run the same command again: "
              "the slices resume from their rows)", file=sys.stderr)
        return 1
    merged = subprocess.run([study, "--spec", spec, "--out", out, "--merge", *extra], text=True,
                            capture_output=True)
    sys.stderr.write(merged.stderr)
    sys.stdout.write(merged.stdout)
    return merged.returncode


if __name__ == "__main__":
    sys.exit(main())
