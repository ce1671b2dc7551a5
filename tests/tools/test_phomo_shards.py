"""A study in slices (phomo-study --shard K/N, --merge) and on a Ray cluster (phomo-shards):
the merged directory equals one machine's run, row by row and in its summary; a missing or a
running slice is refused; a Ray head started by the test (inside a private network namespace
with only loopback) runs the slices."""
import csv
import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

from test_phomo_study import BUILD, ROOT, study, write_spec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from netns import private_network  # noqa: E402

VENV = ROOT / ".venv" / "bin"


def single_run(tmp_path, spec):
    res = study("--spec", spec, "--out", tmp_path / "one", "--jobs", "2")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def rows(path):
    return list(csv.DictReader(open(path)))


def test_slices_merged_equal_the_single_run(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    one = single_run(tmp_path, spec)
    for n in (3, 5):  # 5 slices of 4 starts: one holds none
        out = tmp_path / f"sliced{n}"
        seen = []
        for k in range(n):
            res = study("--spec", spec, "--out", out, "--shard", f"{k}/{n}", "--jobs", "1")
            assert res.returncode == 0, res.stderr
            slice_rows = rows(out / f"shard-{k}-of-{n}" / "starts.csv")
            # the starts at positions k, k + n, ... of the study's list, every method
            assert {int(r["start"]) for r in slice_rows} == set(range(4)[k::n]), (k, n)
            seen += [(r["start"], r["method"]) for r in slice_rows]
        assert len(seen) == len(set(seen)) == 8  # each run in exactly one slice
        res = study("--spec", spec, "--out", out, "--merge")
        assert res.returncode == 0, res.stderr
        assert "8 rows taken from" in res.stderr and "0 to run" in res.stderr
        merged = json.loads(res.stdout)
        assert (out / "starts.csv").read_bytes() == (tmp_path / "one" / "starts.csv").read_bytes()
        assert merged["methods"] == one["methods"] and merged["starts"] == one["starts"] == 4
        assert json.loads((out / "summary.json").read_text())["methods"] == one["methods"]
        assert not list(out.glob("shard-*")), "the slices go once their rows are in the table"


def test_merge_refuses_a_missing_or_a_running_slice(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    one = single_run(tmp_path, spec)
    out = tmp_path / "o"
    assert study("--spec", spec, "--out", out, "--shard", "0/2", "--jobs", "1").returncode == 0
    res = study("--spec", spec, "--out", out, "--merge")
    assert res.returncode == 1 and "4 of 8 runs" in res.stderr and "not merged" in res.stderr, res.stderr
    assert not (out / "summary.json").exists(), "no summary of half a study"
    assert len(rows(out / "starts.csv")) == 4, "the finished slice's rows are kept"
    # a slice still running: its lock held (as phomo-study holds it while it runs)
    assert study("--spec", spec, "--out", out, "--shard", "1/2", "--jobs", "1").returncode == 0
    with open(out / "shard-1-of-2" / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        res = study("--spec", spec, "--out", out, "--merge")
        assert res.returncode != 0 and "still running" in res.stderr, res.stderr
    res = study("--spec", spec, "--out", out, "--merge")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["methods"] == one["methods"]
    assert (out / "starts.csv").read_bytes() == (tmp_path / "one" / "starts.csv").read_bytes()


def test_shard_arguments_are_checked(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    for bad, said in ((["--shard", "2/2"], "0 <= K < N"), (["--shard", "1/0"], "N >= 1"), (["--shard", "3"], "K/N"),
                      (["--shard", "-1/2"], "0 <= K < N"), (["--merge", "--shard", "0/2"], "runs no slice"),
                      (["--merge", "--trace", "0"], "no --trace")):
        res = study("--spec", spec, "--out", tmp_path / "o", *bad)
        assert res.returncode != 0 and said in res.stderr, (bad, res.stderr)
    bad = subprocess.run([VENV / "phomo-shards", "--spec", spec, "--out", tmp_path / "o", "--shards", "0"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "--shards must be >= 1" in bad.stderr, bad.stderr
    bad = subprocess.run([VENV / "phomo-shards", "--spec", spec, "--out", tmp_path / "o", "--shards", "2", "--",
                          "--merge"], capture_output=True, text=True)
    assert bad.returncode != 0 and "not after --" in bad.stderr, bad.stderr


def test_a_ray_cluster_runs_the_slices(tmp_path):
    """A Ray head on this machine, started by the test as a user starts one (`ray start --head`),
    inside a private network namespace; phomo-shards joins it by address, three slices run on
    it, the merge equals the single run."""
    spec = write_spec(tmp_path / "tiny.yml")
    one = single_run(tmp_path, spec)
    home = tmp_path / "home"  # Ray's token and state away from the user's ~/.ray
    home.mkdir()
    env = {**os.environ, "HOME": str(home), "RAY_AUTH_MODE": "token", "RAY_USAGE_STATS_ENABLED": "0",
           "PHOMO_STUDY": str(BUILD / "bin" / "phomo-study")}
    with private_network() as ns:
        def run(*cmd, **kw):
            return subprocess.run([*ns, *map(str, cmd)], env=env, capture_output=True, text=True, timeout=600, **kw)
        assert run(VENV / "ray", "get-auth-token", "--generate").returncode == 0
        head = run(VENV / "ray", "start", "--head", "--port", "6390", "--num-cpus", "2", "--node-ip-address",
                   "127.0.0.1", "--include-dashboard", "false", "--disable-usage-stats")
        try:
            assert head.returncode == 0, head.stdout + head.stderr
            res = run(VENV / "phomo-shards", "--address", "127.0.0.1:6390", "--spec", spec, "--out", tmp_path / "ray",
                      "--shards", "3", "--jobs", "1")
        finally:
            run(VENV / "ray", "stop", "--force")
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Connected to Ray cluster" in res.stderr
    assert sum(f"slice {k}/3 on" in res.stderr and "done" in res.stderr for k in range(3)) == 3
    assert json.loads(res.stdout)["methods"] == one["methods"]
    assert (tmp_path / "ray" / "starts.csv").read_bytes() == (tmp_path / "one" / "starts.csv").read_bytes()
