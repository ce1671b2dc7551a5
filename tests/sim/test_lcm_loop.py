"""The plant closed through LCM: phomo-sim --lockstep and a proportional controller on
its ground truth, in a private network namespace."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from netns import private_network, wait_for_stderr  # noqa: E402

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


def run_loop(tmp_path, frames, controller_frames, timeout=10, plant="free", scene=SCENE, fixed=None):
    (tmp_path / "scene.yml").write_text(scene.replace("PLANT", plant))
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    with private_network() as prefix:
        ctl = subprocess.Popen([*prefix, sys.executable, str(ROOT / "tests" / "sim" / "p_controller.py"), URL, "2.0",
                                str(controller_frames), *([fixed] if fixed else [])], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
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


def run_realtime(tmp_path, frames, with_controller, count=10**9, fixed=None):
    (tmp_path / "scene.yml").write_text(SCENE.replace("PLANT", "free"))
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    with private_network() as prefix:
        ctl = None
        if with_controller:
            ctl = subprocess.Popen([*prefix, sys.executable, str(ROOT / "tests" / "sim" / "p_controller.py"), URL, "2.0",
                                    str(count), *([fixed] if fixed else [])], env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE)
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


def test_realtime_watchdog_expires_one_twist_under_load(tmp_path):
    """One 0.1 m/s twist, then silence, with both cores busy: the plant applies it for at
    most the watchdog (0.2 s) plus a frame, not until the next twist (issue 12: 72-87
    frames, 2.9-3.5 s). The camera moves at most 0.1 m/s x 0.24 s."""
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        out = run_realtime(tmp_path, 50, True, count=1, fixed="0.1,0,0,0,0,0")
    finally:
        for b in burners:
            b.kill()
            b.wait()
    start = [0.06, -0.04, 1.15, 0.1, -0.08, 0.4]
    moved = sum((a - b) ** 2 for a, b in zip(out["final_cMo"][:3], start[:3])) ** 0.5
    assert out["expired_twists"] == 1, out
    assert 0.0 < moved <= 0.1 * (0.2 + 0.04) + 1e-9, (moved, out)


@pytest.mark.parametrize("twist, limited, refused", [
    ("1e30,0,0,0,0,0", True, False), ("1e308,1e308,1e308,1e308,1e308,1e308", True, False),
    ("100,0,0,0,0,0", True, False), ("0,0,0,0,0,50", True, False), ("0.5,0,0,0,0,1.5", False, False)])
def test_absurd_twists_are_limited_never_integrated(tmp_path, twist, limited, refused):
    """The plant's speed limits (1 m/s, 2 rad/s by default) scale a twist down whole;
    the pose stays finite and moves at most the limit x dt per frame (issue 12: 1e30 m/s
    put the camera at -4e28 m, 1e308 made the pose NaN)."""
    sim = run_loop(tmp_path, 10, 10, fixed=twist)
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    start = [0.06, -0.04, 1.15, 0.1, -0.08, 0.4]
    assert all(map(math.isfinite, out["final_cMo"])), out
    assert out["limited_twists"] == (10 if limited else 0) and out["refused_twists"] == 0
    v = [float(x) for x in twist.split(",")]
    scale = min(1.0, 1.0 / max(math.hypot(*v[:3]), 1e-300), 2.0 / max(math.hypot(*v[3:]), 1e-300))
    lin = min(math.hypot(*v[:3]), 1.0) if math.isfinite(math.hypot(*v[:3])) else 1.0
    # the camera centre moves at most |v| t (a screw motion is no longer than its translation)
    from phomo_host.plot import rotation
    import numpy as np
    c0 = -rotation(start[3:]).T @ np.array(start[:3])
    c1 = -rotation(out["final_cMo"][3:]).T @ np.array(out["final_cMo"][:3])
    assert np.linalg.norm(c1 - c0) <= lin * 10 * 0.04 + 1e-9, (np.linalg.norm(c1 - c0), scale)


def test_the_plant_follows_one_controller_of_two(tmp_path):
    """Two controllers answer every frame (different instances, opposite twists): the plant
    follows the first one heard and ignores the other, and says so (issue 12: it took
    whichever answer came first, frame by frame)."""
    (tmp_path / "scene.yml").write_text(SCENE.replace("PLANT", "free"))
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    script = str(ROOT / "tests" / "sim" / "p_controller.py")
    with private_network() as prefix:
        a = subprocess.Popen([*prefix, sys.executable, script, URL, "2.0", str(10**9), "0.01,0,0,0,0,0", "1"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for_stderr(a, "listening on")  # the first controller is subscribed first
        b = subprocess.Popen([*prefix, sys.executable, script, URL, "2.0", str(10**9), "-0.01,0,0,0,0,0", "2"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for_stderr(b, "listening on")
        try:
            sim = subprocess.run([*prefix, str(BUILD / "bin" / "phomo-sim"), "--scene", str(tmp_path / "scene.yml"),
                                  "--lockstep", "--frames", "30", "--lcm-url", URL], capture_output=True, text=True,
                                 timeout=120)
        finally:
            for p in (a, b):
                p.kill()
                p.wait()
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    assert out["foreign_twists"] >= 25 and out["instance_changes"] == 0, out
    assert "twists from a second controller" in sim.stderr
    # one instance only drove it: 30 frames at 0.01 m/s one way, not a random walk
    start = [0.06, -0.04, 1.15, 0.1, -0.08, 0.4]
    from phomo_host.plot import rotation
    import numpy as np
    c0 = -rotation(start[3:]).T @ np.array(start[:3])
    c1 = -rotation(out["final_cMo"][3:]).T @ np.array(out["final_cMo"][:3])
    assert abs(np.linalg.norm(c1 - c0) - 30 * 0.04 * 0.01) < 1e-6, np.linalg.norm(c1 - c0)
