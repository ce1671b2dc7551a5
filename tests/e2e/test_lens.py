"""A camera with lens distortion, end to end (issue 14): the simulator renders through a
barrel lens (OpenCV's model) and writes that calibration; phomo-ctl --teach undistorts the
taught average (it matches the pinhole render of the same pose) and keeps the coefficients;
servoing from a 6-DOF displacement on the distorted stream converges, the default
configuration unchanged."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from netns import private_network  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
LENS = "[-0.22, 0.05, 0.0008, -0.0005, 0.0]"
DESIRED = "[0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]"


def scene(tmp, name, distortion, start):
    p = tmp / name
    lens = f", distortion: {distortion}" if distortion else ""
    p.write_text(f"camera: {{width: 320, height: 240, fovy: 50{lens}}}\n"
                 f"poses:\n  desired: {DESIRED}\n  start: {start}\n")
    return p


def png(path):
    import matplotlib.image as mpimg
    return (mpimg.imread(path) * 255).round()


def test_a_distorted_camera_is_taught_and_servoed(tmp_path):
    still = scene(tmp_path, "still.yml", LENS, DESIRED)
    pinhole = scene(tmp_path, "pinhole.yml", None, DESIRED)
    moved = scene(tmp_path, "moved.yml", LENS, "[0.04, -0.03, 1.28, 0.03, -0.02, 0.3]")
    sim = BUILD / "bin" / "phomo-sim"
    for s, out in ((still, "lens.png"), (pinhole, "pin.png")):
        subprocess.run([sim, "--scene", s, "--snapshot", tmp_path / out, "--at", "desired"], check=True, capture_output=True)
    assert "-0.22" in (tmp_path / "lens.png.yml").read_text()  # the calibration names the lens
    taught = tmp_path / "taught"
    with private_network() as prefix:
        streaming = subprocess.Popen([*prefix, sim, "--scene", still, "--realtime", "--frames", "150", "--lcm-url", URL],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            (tmp_path / "teach.yml").write_text(f"control:\n  zstar: {json.loads(DESIRED)[2]}\n")  # the goal depth: teaching asks for it
            teach = subprocess.run([*prefix, BUILD / "bin" / "phomo-ctl", "--camera", tmp_path / "lens.png.yml", "--lcm-url",
                                    URL, "--config", tmp_path / "teach.yml", "--teach", taught], capture_output=True,
                                   text=True, timeout=60)
        finally:
            streaming.kill()
            streaming.wait()
        assert teach.returncode == 0, teach.stderr
        assert "lens distortion" in teach.stderr or "-0.22" in (taught / "camera.yml").read_text(), teach.stderr
        # the taught image is the pinhole image of the pose, not what the sensor saw
        t, pin, lens = png(taught / "desired.png"), png(tmp_path / "pin.png"), png(tmp_path / "lens.png")
        inner = (slice(12, -12), slice(12, -12))
        undistorted_err = np.abs(t - pin)[inner].mean()
        sensor_err = np.abs(lens - pin)[inner].mean()
        print(f"taught vs pinhole render: {undistorted_err:.2f} gray levels (the sensor's image: {sensor_err:.2f})")
        assert undistorted_err < 0.2 * sensor_err and undistorted_err < 3.0
        assert "-0.22" in (taught / "camera.yml").read_text()
        assert "zstar: " + repr(float(json.loads(DESIRED)[2])) in (taught / "goal.yml").read_text()  # served on it below

        ctl = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-ctl", "--desired", taught, "--lcm-url", URL],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            run = subprocess.run([*prefix, sim, "--scene", moved, "--lockstep", "--frames", "600", "--stop-on-converged",
                                  "--lcm-url", URL], capture_output=True, text=True, timeout=300)
        finally:
            ctl.terminate()
            _, err = ctl.communicate(timeout=10)
    assert run.returncode == 0, run.stderr
    assert "lens distortion (5 coefficients)" in err, err
    res = json.loads(run.stdout)
    print({k: res[k] for k in ("converged", "frames", "final_translation_error_m", "final_rotation_error_deg")})
    assert res["converged"]
    assert res["final_translation_error_m"] < 2e-4 and res["final_rotation_error_deg"] < 0.02


def test_offline_tools_undistort_with_the_calibration(tmp_path):
    """Issue 24: phomo-moments and phomo-tune refused a calibration with distortion. Now they
    undistort with the controller's maps: the features of a snapshot through the lens, with
    its calibration, match the pinhole snapshot's of the same pose (the issue's bounds), for
    the pose the image was taught at and for one 4 cm and 17 deg away."""
    sim, tool = BUILD / "bin" / "phomo-sim", BUILD / "bin" / "phomo-moments"
    feats = {}
    for pose, name in ((DESIRED, "goal"), ("[0.04, -0.03, 1.28, 0.03, -0.02, 0.3]", "off")):
        for lens, kind in ((LENS, "lens"), (None, "pin")):
            s = scene(tmp_path, f"{name}-{kind}.yml", lens, pose)
            out = tmp_path / f"{name}-{kind}.png"
            subprocess.run([sim, "--scene", s, "--snapshot", out], check=True, capture_output=True)
            desired = tmp_path / f"goal-{kind}.png"
            r = subprocess.run([tool, out, "--camera", f"{out}.yml", "--features", "6dof", "--desired", desired,
                                "--zstar", "1.2", "--json"], capture_output=True, text=True)
            assert r.returncode == 0, r.stderr
            j = json.loads(r.stdout)
            assert j["undistorted"] is (lens is not None)
            feats[name, kind] = dict(zip(j["features"]["names"], j["features"]["values"]))
    for name in ("goal", "off"):
        a, b = feats[name, "lens"], feats[name, "pin"]
        d = {k: abs(a[k] - b[k]) for k in a}
        print(name, {k: f"{v:.2e}" for k, v in d.items()})
        assert d["xn"] <= 2e-4 and d["yn"] <= 2e-4 and d["an"] <= 2e-3 and d["alpha"] <= 5e-4, (name, d)
    assert feats["off", "pin"]["xn"] != feats["goal", "pin"]["xn"]  # the two poses differ in the features
    # phomo-tune takes the same calibration (it refused it before)
    r = subprocess.run([BUILD / "bin" / "phomo-tune", tmp_path / "goal-lens.png", "--camera", tmp_path / "goal-lens.png.yml",
                        "--step", "10", "--out", tmp_path / "tune"], capture_output=True, text=True)
    assert r.returncode == 0 and (tmp_path / "tune" / "tune.json").exists(), r.stderr
