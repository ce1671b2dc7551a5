"""The plant closed through LCM: phomo-sim --lockstep and a proportional controller on
its ground truth, in a private network namespace."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from netns import private_network  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
SCENE = """camera: {width: 160, height: 120, fovy: 45}
target: {generator: texture, width: 2.0, height: 1.5, pixels: 512}
plant: {type: PLANT, dt: 0.04}
poses:
  desired: [0.0, 0.0, 1.0, 0.0, 0.0, 0.1]
  start: [0.06, -0.04, 1.15, 0.1, -0.08, 0.4]
"""


def run_loop(tmp_path, frames, controller_frames, timeout=10, plant="free", scene=SCENE):
    (tmp_path / "scene.yml").write_text(scene.replace("PLANT", plant))
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    with private_network() as prefix:
        ctl = subprocess.Popen([*prefix, sys.executable, str(ROOT / "tests" / "sim" / "p_controller.py"), URL, "2.0",
                                str(controller_frames)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            sim = subprocess.run([*prefix, str(BUILD / "bin" / "phomo-sim"), "--scene", str(tmp_path / "scene.yml"),
                                  "--lockstep", "--frames", str(frames), "--timeout", str(timeout), "--lcm-url", URL],
                                 capture_output=True, text=True, timeout=120)
        finally:
            ctl.kill()
            ctl.wait()
    return sim


@pytest.mark.parametrize("plant, tol_m, tol_deg", [("free", 1e-6, 1e-4), ("arm", 1e-4, 1e-2)])
def test_lockstep_proportional_controller_reaches_the_desired_pose(tmp_path, plant, tol_m, tol_deg):
    scene = SCENE if plant == "free" else SCENE.replace("1.0, 0.0, 0.0, 0.1]", "1.2, 0.0, 0.0, 0.1]").replace(
        "1.15, 0.1", "1.35, 0.1")  # inside the arm's reach (camera heights 1.05 to 2.1 m)
    sim = run_loop(tmp_path, 200, 10**9, plant=plant, scene=scene)
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    assert out["frames"] == 200 and out["stale_twists"] == 0 and out["non_finite_twists"] == 0
    # e_k = (1 - 2 * 0.04)^k e_0: 200 steps take 0.19 m to ~1e-8 m (the free camera; the
    # arm's actuators follow the twist to ~1e-3, which the loop corrects each step)
    assert out["final_translation_error_m"] < tol_m, out
    assert out["final_rotation_error_deg"] < tol_deg, out


def test_lockstep_times_out_with_a_clear_error(tmp_path):
    sim = run_loop(tmp_path, 50, 5, timeout=1)  # the controller stops answering after 5 frames
    assert sim.returncode == 3
    assert "no twist answered frame 5" in sim.stderr


def run_realtime(tmp_path, frames, with_controller):
    (tmp_path / "scene.yml").write_text(SCENE.replace("PLANT", "free"))
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    with private_network() as prefix:
        ctl = None
        if with_controller:
            ctl = subprocess.Popen([*prefix, sys.executable, str(ROOT / "tests" / "sim" / "p_controller.py"), URL, "2.0",
                                    str(10**9)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            sim = subprocess.run([*prefix, str(BUILD / "bin" / "phomo-sim"), "--scene", str(tmp_path / "scene.yml"),
                                  "--realtime", "--frames", str(frames), "--watchdog", "0.2", "--lcm-url", URL],
                                 capture_output=True, text=True, timeout=60)
        finally:
            if ctl:
                ctl.kill()
                ctl.wait()
    assert sim.returncode == 0, sim.stderr
    return json.loads(sim.stdout)


def test_realtime_without_a_controller_holds_still(tmp_path):
    out = run_realtime(tmp_path, 25, False)  # 1 s of wall-clock frames, no twist ever
    start = [0.06, -0.04, 1.15, 0.1, -0.08, 0.4]
    assert out["final_cMo"] == pytest.approx(start, abs=1e-12)


def test_realtime_with_a_controller_moves_towards_the_goal(tmp_path):
    out = run_realtime(tmp_path, 75, True)  # 3 s: the controller's first answers may miss a tick
    # e(t) ~ exp(-2 t) e0 from 0.19 m: a few centimetres or less after 3 s, whatever the jitter
    assert out["final_translation_error_m"] < 0.02, out


def test_dropped_frames_are_not_published(tmp_path):
    # 50 frames with every 5th dropped: exactly 40 are published. The controller quits after
    # answering 40; one more published frame would go unanswered and time the run out.
    scene = SCENE.replace("poses:", "faults: {drop_every: 5}\nposes:")
    sim = run_loop(tmp_path, 50, 40, timeout=2, scene=scene)
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    assert out["dropped"] == 10 and out["frames"] == 50
