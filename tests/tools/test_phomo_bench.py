"""phomo-bench's JSON contract (DESIGN.md): entries, fields and sizes; no timing asserted."""
import json
import math
import os
import subprocess
from pathlib import Path

BUILD = Path(os.environ.get("PHOMO_BUILD", Path(__file__).resolve().parents[2] / "build"))


def test_bench_json_contract():
    res = subprocess.run([str(BUILD / "bin" / "phomo-bench"), "--width", "64", "--height", "48",
                          "--frames", "5", "--json"], capture_output=True, text=True, check=True)
    results = json.loads(res.stdout)["results"]
    names = {r["name"] for r in results}
    assert {"moments_none_o8", "moments_gauss_o8", "moments_quartic_o8",
            "reference_moments_o8"} <= names
    for r in results:
        assert (r["width"], r["height"]) == (64, 48)
        assert r["frames"] >= 3
        assert 0 < r["median_us"] <= r["p99_us"] <= r["max_us"]
        assert math.isfinite(r["speedup_vs_reference"])


def test_bench_rejects_half_a_size():
    res = subprocess.run([str(BUILD / "bin" / "phomo-bench"), "--width", "64"],
                         capture_output=True, text=True)
    assert res.returncode == 2
    assert "give both --width and --height" in res.stderr.splitlines()[0]
