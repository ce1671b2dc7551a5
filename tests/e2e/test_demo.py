"""End to end in the simulator through LCM (private network namespace when root): the
demo task (the default: the plane's homography, 6 DOF, parts of the scene entering and
leaving the view), a 4-DOF task with plain moments on black, and the demo task on the
arm plant through its driver."""
import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
SCENES = ROOT / "tests" / "e2e" / "scenes"


def demo(tmp_path, scene=None, config=None, frames=1500):
    env = dict(os.environ, OUT=str(tmp_path / "demo"), BUILD=str(BUILD), PY=str(ROOT / ".venv" / "bin" / "python"),
               MAX_FRAMES=str(frames), SCENE=str(scene or ""), CONFIG=str(config or ""))
    res = subprocess.run(["bash", ROOT / "tools" / "demo.sh"], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    # it ends by naming what it wrote (each of which exists) and the next command
    listing = res.stdout[res.stdout.index("wrote "):]
    for f in ("summary.json", "run.lcmlog", "report/index.html", "ctl.log", "sim.json"):
        assert f in listing and (tmp_path / "demo" / f).exists(), f
    assert "next:" in listing and "phomo-log info" in listing
    return json.loads((tmp_path / "demo" / "summary.json").read_text())


def test_demo_task_converges_to_a_tenth_of_a_millimetre_on_a_straight_line(tmp_path):
    s = demo(tmp_path)
    print(s)
    assert s["converged"]
    # issue 11's accuracy goal, and the position-based law's straight line (the camera
    # centre's largest deviation from the segment start-goal)
    assert s["final_translation_error_m"] <= 1e-4 and s["final_rotation_error_deg"] <= 0.01
    assert s["path_max_deviation_m"] <= 0.01 * s["path_straight_m"]
    assert s["path_length_m"] <= 1.02 * s["path_straight_m"]
    # misses are timing, reported and not asserted (this machine is shared): the controller's
    # counter must agree with the frames' own arrival-to-publication times
    assert s["deadline_misses"] == s["frames_over_deadline"], s
    assert s["per_frame_allocations"] == 0  # counted inside the running controller
    assert "homography" in s["modes_seen"] and "converged" in s["modes_seen"], s["modes_seen"]


def test_four_dof_plain_moments_on_black_converge(tmp_path):
    s = demo(tmp_path, SCENES / "plain4.scene.yml", SCENES / "plain4.ctl.yml", frames=800)
    print(s)
    assert s["converged"]
    assert s["final_translation_error_m"] <= 1e-3 and s["final_rotation_error_deg"] <= 0.1


def test_arm_plant_converges_through_its_driver(tmp_path):
    # the 4-DOF task with plain moments on a small target on black
    s = demo(tmp_path, SCENES / "arm.scene.yml", SCENES / "plain4.ctl.yml", frames=800)
    print(s)
    assert s["converged"]
    assert s["final_translation_error_m"] <= 1e-3 and s["final_rotation_error_deg"] <= 0.1


def test_arm_plant_commanded_at_the_flange_converges(tmp_path):
    """The controller publishes the flange twist (robot.hand_eye, lcm.flange_twist) under
    acceleration limits; the arm plant takes only that channel (plant.command: flange)
    and maps it back through its own hand-eye transform, a rotated one."""
    s = demo(tmp_path, SCENES / "arm_flange.scene.yml", SCENES / "arm_flange.ctl.yml", frames=800)
    print(s)
    assert s["converged"]
    assert s["final_translation_error_m"] <= 1e-3 and s["final_rotation_error_deg"] <= 0.1
    from phomo_host import logio, types
    log = logio.read(tmp_path / "demo" / "run.lcmlog", channels={"PHOMO_FLANGE_TWIST", "PHOMO_TWIST"})
    fl = [types.decode(e.data) for e in log.channel("PHOMO_FLANGE_TWIST")]
    cam = [types.decode(e.data) for e in log.channel("PHOMO_TWIST")]
    assert len(fl) == len(cam) > 100 and all(f.frame_id == "flange" for f in fl)
    # the acceleration limit held on every servo frame (twist status 0 or 2)
    import numpy as np
    served = [t for t in cam if t.image_utime and t.status in (0, 2)]
    for a, b in zip(served, served[1:]):
        dt = (b.image_utime - a.image_utime) / 1e6
        if 0 < dt < 0.1:
            assert np.linalg.norm(np.subtract(b.linear, a.linear)) <= 0.5 * dt + 1e-9
            assert np.linalg.norm(np.subtract(b.angular, a.angular)) <= 2.0 * dt + 1e-9


def test_six_dof_demo_on_the_arm_plant_converges_with_the_default(tmp_path):
    # the default scene's 6-DOF task (tilts of 5 deg, 20 deg about the optical axis) on the
    # arm, driven through its Jacobian, with the shipped configuration (homography)
    s = demo(tmp_path, SCENES / "arm6.scene.yml", None, frames=1500)
    print(s)
    assert s["converged"]
    assert s["final_translation_error_m"] <= 1e-4 and s["final_rotation_error_deg"] <= 0.01
    assert s["per_frame_allocations"] == 0
    # the path is measured (docs/validation.md reports it): near the straight line (the
    # partitioned default before went 0.62 m for 0.16 m)
    assert s["path_straight_m"] > 0.1
    assert s["path_length_m"] <= 1.05 * s["path_straight_m"]
    assert s["path_max_deviation_m"] <= 0.02 * s["path_straight_m"]
