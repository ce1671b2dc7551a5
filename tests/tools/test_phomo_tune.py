"""phomo-tune from the outside: the thesis's symmetric rectangle (2.4.4.1) gives its
responsiveness maxima at 0 and 180 degrees, and the outputs a user reads are written."""
import json
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
TOOL = BUILD / "bin" / "phomo-tune"


def test_rectangle_maxima_and_outputs(tmp_path):
    subprocess.run([sys.executable, ROOT / "tools" / "examples" / "rectangle.py", tmp_path], check=True,
                   capture_output=True)
    res = subprocess.run([TOOL, tmp_path / "rect.pgm", "--camera", tmp_path / "cam.yml", "--rs", "1",
                          "--step", "5", "--out", tmp_path / "t"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    t = json.loads((tmp_path / "t" / "tune.json").read_text())
    c = t["criteria"]
    assert c["responsiveness"]["maxima_deg"] == [0.0, 180.0]
    # rs1 on the rectangle: orthogonal P2 every 60 degrees from 30 (thesis Fig. 2.8(b))
    assert c["orthogonality"]["zeros_deg"] == [30.0, 90.0, 150.0, 210.0, 270.0, 330.0]
    assert c["conditioning"]["condition"] <= c["default"]["condition"]
    assert c["conditioning"]["d1_deg"] != c["conditioning"]["d2_deg"]
    # the figures: drawn by the host package from the data phomo-tune wrote
    plot = subprocess.run([ROOT / ".venv" / "bin" / "phomo-plot", "tune", tmp_path / "t"], capture_output=True, text=True)
    assert plot.returncode == 0, plot.stderr
    for name in ["responsiveness.png", "orthogonality.png", "conditioning.png"]:
        img = mpimg.imread(tmp_path / "t" / name)
        assert img.shape[0] > 400 and img.shape[1] > 600
    rows = (tmp_path / "t" / "conditioning.csv").read_text().splitlines()
    assert len(rows) == 1 + 72 and len(rows[1].split(",")) == 72


def test_errors(tmp_path):
    for args, needle in [([], "missing DESIRED"), (["x.png", "--camera", "c.yml"], "missing --out"),
                         (["x.png", "--camera", "c.yml", "--out", str(tmp_path), "--step", "7"], "--step must divide"),
                         (["x.png", "--camera", str(tmp_path / "none.yml"), "--out", str(tmp_path)], "cannot read camera file")]:
        res = subprocess.run([TOOL, *args], capture_output=True, text=True)
        assert res.returncode != 0
        assert needle in res.stderr.splitlines()[0], res.stderr
