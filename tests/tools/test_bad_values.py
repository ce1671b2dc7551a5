"""Bad values on the command line and in files: each a one-line error that names the
option, key or file, and the usage (2) or input (1) exit code; never a crash, a hang,
nulls in the output or a silent default (issue 12)."""
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
BIN = BUILD / "bin"


@pytest.fixture(scope="module")
def snap(tmp_path_factory):
    d = tmp_path_factory.mktemp("snap")
    subprocess.run([BIN / "phomo-sim", "--snapshot", d / "s.png", "--at", "desired"], check=True, capture_output=True)
    return d


def scene(tmp, text):
    p = tmp / "scene.yml"
    p.write_text(text)
    return p


def spec_with_lens(tmp, lens="[0.1, 0.2, 0.3]"):
    # three coefficients are no OpenCV model (4, 5 or 8): the study's scene is refused
    scene(tmp, f"camera: {{width: 160, height: 120, distortion: {lens}}}\n")
    p = tmp / "spec.yml"
    p.write_text("scene: scene.yml\ndesired: [0, 0, 1.2, 0, 0, 0]\nstarts: [[0.01, 0, 1.2, 0, 0, 0]]\n"
                 "control: {iterations: 5, dt: 0.04}\nmethods:\n  - {name: default, config: default}\n")
    return p


CASES = [
    (lambda s, t: [BIN / "phomo-moments", s / "s.png", "--camera", s / "s.png.yml", "--plane", "nan,0,0", "--interaction"],
     2, "--plane: not a finite number"),
    (lambda s, t: [BIN / "phomo-moments", s / "s.png", "--camera", s / "s.png.yml", "--depth", "inf"], 2, "--depth"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "faults: {latency_ms: .inf}\n"), "--snapshot", t / "x.png"],
     1, "faults.latency_ms"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "faults: {latency_ms: 1e12}\n"), "--snapshot", t / "x.png"],
     1, "faults.latency_ms"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "camera: {width: abc}\n"), "--snapshot", t / "x.png"],
     1, "camera.width"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "plant: {max_linear_speed: 0}\n"), "--snapshot", t / "x.png"],
     1, "plant.max_linear_speed"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", t, "--snapshot", t / "x.png"], 1, "not a scene file"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "camera: {distortion: [0.1, 0.2, 0.3]}\n"), "--snapshot",
                   t / "x.png"], 1, "camera.distortion"),
    (lambda s, t: [BIN / "phomo-sim", "--scene", scene(t, "camera: {distortion: [.nan, 0, 0, 0]}\n"), "--snapshot",
                   t / "x.png"], 1, "camera.distortion"),
    (lambda s, t: [BIN / "phomo-sim", "--snapshot", t / "x.png", "--pose", "nan,0,1.2,0,0,0"], 2, "--pose"),
    (lambda s, t: [BIN / "phomo-sim", "--timeout", "1e999"], 2, "--timeout"),
    (lambda s, t: [BIN / "phomo-bench", "--frames", "4294967297"], 2, "--frames: out of range"),
    (lambda s, t: [BIN / "phomo-study", "--spec", spec_with_lens(t), "--out", t / "out"], 1, "camera.distortion"),
    (lambda s, t: [BIN / "phomo-ctl", "--inject-every", "99999999999"], 2, "--inject-every: out of range"),
]


@pytest.mark.parametrize("i", range(len(CASES)))
def test_bad_value_is_a_named_error(i, snap, tmp_path):
    make, code, needle = CASES[i]
    args = make(snap, tmp_path)
    res = subprocess.run(args, capture_output=True, text=True, timeout=30)
    assert res.returncode == code and needle in res.stderr, (args, res.returncode, res.stderr)
    assert "null" not in res.stdout and "Traceback" not in res.stderr
    assert not (tmp_path / "x.png").exists(), "nothing written on a refused input"


@pytest.mark.parametrize("tool", ["phomo-ctl", "phomo-sim", "phomo-study", "phomo-camera", "phomo-moments", "phomo-tune",
                                  "phomo-bench", "phomo-latency", "phomo-log", "phomo-plot", "phomo-monitor",
                                  "phomo-shards"])
def test_every_tool_has_version_and_help(tool):
    path = BIN / tool if (BIN / tool).exists() else ROOT / ".venv" / "bin" / tool
    v = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=20)
    assert v.returncode == 0 and v.stdout.strip() == f"{tool} 0.4.0", (v.stdout, v.stderr)
    h = subprocess.run([path, "--help"], capture_output=True, text=True, timeout=20)
    assert h.returncode == 0 and "usage" in h.stdout.lower(), h.stdout
    # every option says what it is: text beside it, or on the (deeper indented) next line
    lines = h.stdout.splitlines()
    options = 0
    for i, line in enumerate(lines):
        if not line.startswith("  -"):
            continue
        options += 1
        beside = len(re.split(r"\s{2,}", line.strip())) >= 2
        below = lines[i + 1] if i + 1 < len(lines) else ""
        assert beside or (below.startswith(" " * 8) and not below.strip().startswith("-")), f"{tool}: {line!r} undocumented"
    assert options >= 2, h.stdout
