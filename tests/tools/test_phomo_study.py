"""phomo-study on a tiny spec: summary, per-start rows, maps, and resuming."""
import csv
import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))

SPEC = """scene: {scene}
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid: {{depths: [1.9], half_extent: 0.1, lateral: 2, rotation_z_deg: 15}}
control: {{iterations: 120}}
methods:
  - {{name: hybrid, kind: hybrid, weight: quartic, border: 0.01, features: 4dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}}
  - {{name: plain, kind: moments, weight: none, features: 4dof, lhat: desired, gain: 2.0}}
"""


def run(spec, out, *extra):
    res = subprocess.run([BUILD / "bin" / "phomo-study", "--spec", spec, "--out", out, "--jobs", "2", *extra],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout), res.stderr


def test_tiny_study_and_resume(tmp_path):
    spec = tmp_path / "tiny.yml"
    spec.write_text(SPEC.format(scene=ROOT / "studies" / "texture.scene.yml"))
    summary, _ = run(spec, tmp_path / "out")
    m = summary["methods"]
    assert summary["starts"] == 4 and m["hybrid"]["total"] == 4 and m["plain"]["total"] == 4
    # plain moments on a texture that overflows the view: the zero-border assumption fails
    assert m["hybrid"]["converged"] >= m["plain"]["converged"]
    assert m["hybrid"]["rate"] == m["hybrid"]["converged"] / 4
    rows = list(csv.DictReader(open(tmp_path / "out" / "starts.csv")))
    assert len(rows) == 8 and {r["method"] for r in rows} == {"hybrid", "plain"}
    assert (tmp_path / "out" / "map_hybrid.png").exists()
    again, err = run(spec, tmp_path / "out")  # resumable: nothing left to run, same result
    assert "0 to run" in err
    assert again["methods"] == summary["methods"]
