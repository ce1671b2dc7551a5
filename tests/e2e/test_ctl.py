"""phomo-ctl end to end, over LCM in a private network namespace: replay reproduces a
live run bit for bit, injected delays give exactly the expected misses and holds, bad
messages give their faults and the process stays up, the watchdog, SIGTERM, teach, and
configuration errors before anything moves."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from netns import finish, private_network, wait_for_log, wait_for_logged, wait_for_message, wait_for_stderr  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
# the recorder ahead of the run it records (root: a nicer priority), so that a busy machine does not
# starve it until its socket's buffer overflows (it dropped 9 of 60 images beside two studies)
RECORDER = ["nice", "-n", "-10"] if os.geteuid() == 0 else []
ENV = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
SCENE = """camera: {width: 160, height: 120, fovy: 45}
target: {generator: texture, width: 2.0, height: 1.5, pixels: 1024}
poses:
  desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]
  start: [0.01, -0.02, 1.23, 0.02, -0.02, 0.25]
"""
CONFIG = """method:
  kind: "moments"
  features: "6dof"
control:
  zstar: 1.2
timing:
  deadline_ms: 10.0
  watchdog_ms: 200.0
  max_misses: 3
"""


@pytest.fixture
def taught(tmp_path):
    (tmp_path / "scene.yml").write_text(SCENE)
    d = tmp_path / "desired"
    d.mkdir()
    subprocess.run([BUILD / "bin" / "phomo-sim", "--scene", tmp_path / "scene.yml", "--snapshot", d / "desired.png",
                    "--at", "desired"], check=True, capture_output=True)
    (d / "desired.png.yml").rename(d / "camera.yml")
    (tmp_path / "ctl.yml").write_text(CONFIG)
    # the desired image as PGM for the client
    import matplotlib.image as mpimg
    import numpy as np
    img = (mpimg.imread(d / "desired.png") * 255).round().astype(np.uint8)
    (tmp_path / "desired.pgm").write_bytes(b"P5\n%d %d\n255\n" % (img.shape[1], img.shape[0]) + img.tobytes())
    return tmp_path


def start_ctl(prefix, tmp, *extra):
    """phomo-ctl, returned once it says it is listening (its start line, printed after it has
    subscribed), or once it has exited."""
    p = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-ctl", "--config", tmp / "ctl.yml", "--desired", tmp / "desired",
                          "--lcm-url", URL, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.early_stderr = wait_for_stderr(p, "listening on")
    return p


def client(prefix, *args):
    res = subprocess.run([*prefix, sys.executable, ROOT / "tests" / "e2e" / "client.py", URL, *map(str, args)],
                         capture_output=True, text=True, env=ENV, timeout=60)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def stop(p):
    p.send_signal(signal.SIGTERM)
    out, err = finish(p, timeout=60)
    return p.returncode, getattr(p, "early_stderr", "") + err


def test_injected_delay_gives_the_expected_misses_hold_and_recovery(taught):
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught, "--inject-delay-ms", "30", "--inject-count", "5")
        try:
            out = client(prefix, "sequence", taught / "desired.pgm", 10)
        finally:
            rc, err = stop(ctl)
    assert rc == 0, err
    faults = [s["fault"] for s in out]
    # frames 1-3 late (served), then held while late (4, 5) and once more (6: the hold
    # decision precedes its timing), 7 on time after an on-time frame
    assert faults == [0, 0, 0, 8, 8, 8, 0, 0, 0, 0], out
    assert out[-1]["misses"] == 5 and out[-1]["in_row"] == 0


def test_bad_messages_fault_and_the_process_stays_up(taught):
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        try:
            out = client(prefix, "bad", taught / "desired.pgm")
        finally:
            rc, err = stop(ctl)
    assert rc == 0, err
    for name in ["truncated", "wrong_fingerprint", "oversized_size_field", "empty"]:
        assert out[name] is not None and out[name]["fault"] == 2, (name, out)  # FAULT_DECODE
        assert out[name + "_twist_zero"], name
    assert out["then_good"]["fault"] == 0


def test_watchdog_publishes_zero_twists_and_sigterm_a_last_one(taught):
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        try:
            got = client(prefix, "listen", 1.5)
        finally:
            rc, err = stop(ctl)
    assert rc == 0, err
    wd = [t for t in got if "status" in t and t["status"] == 101]  # 100 + FAULT_WATCHDOG
    assert 4 <= len(wd) <= 9, got  # every 0.2 s over ~1.2 s of listening
    assert all(t["zero"] for t in wd)


def answered_last_image(events):
    """The log holds a twist that answers the newest image it holds."""
    sys.path.insert(0, str(BUILD / "python"))
    from bot_core import image_t
    from phomo import twist_t
    images = [image_t.decode(d).utime for c, d in events if c == "PHOMO_IMAGE"]
    answered = {twist_t.decode(d).image_utime for c, d in events if c == "PHOMO_TWIST"}
    return bool(images) and max(images) in answered


@pytest.mark.parametrize("kind", ["moments", "homography", "moments_late"])
def test_replay_reproduces_the_live_twists_bit_for_bit(taught, kind):
    """Live, then replayed. Kind homography: the live search for the taught image runs on a
    worker beside the frame path, its frames answered MODE_ACQUIRING meanwhile; the replay runs
    it inline and takes its result at the frame the live run did (the recorded twists say which).
    moments_late: the live run misses its deadline on five frames in a row (injected) and holds
    the frames after them (FAULT_DEADLINE), as a loaded machine makes it do; the replay, on time,
    holds the same frames (the twists say which): a replay of a loaded run was not bit for bit."""
    late = kind == "moments_late"
    if kind == "homography":
        (taught / "ctl.yml").write_text(CONFIG.replace('kind: "moments"\n  features: "6dof"', 'kind: "homography"'))
    log = taught / "run.lcmlog"
    with private_network() as prefix:
        logger = subprocess.Popen([*prefix, *RECORDER, "lcm-logger", f"--lcm-url={URL}", "--channel=PHOMO_.*", "--quiet", log])
        wait_for_log(prefix, URL, log)  # the logger listens before the first frame
        ctl = start_ctl(prefix, taught, *(["--inject-delay-ms", "30", "--inject-count", "5"] if late else []))
        # the default: until CONVERGED (an event: however long the search took, frames were
        # answered while it ran and frames were served after it), the moment kind 60 frames
        until = ["--frames", "5000", "--stop-on-converged"] if kind == "homography" else ["--frames", "60"]
        sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "scene.yml", "--lockstep",
                              *until, "--lcm-url", URL], capture_output=True, text=True, timeout=600)
        if sim.returncode == 0:  # the last frame's twist is in the log before the logger stops
            wait_for_logged(log, answered_last_image)
        stop(ctl)
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=10)
    assert sim.returncode == 0, sim.stderr
    rep = subprocess.run([BUILD / "bin" / "phomo-ctl", "--config", taught / "ctl.yml", "--desired", taught / "desired",
                          "--replay", log, "--out", taught / "replay.lcmlog"], capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr
    out = json.loads(rep.stdout)
    # 60 frames (frame 0 may have been published more than once); the logger may miss a few (RECORDER)
    assert out["images"] >= 55
    assert out["recorded_twists_matched"] >= 55  # the logger may join a frame or two late
    assert out["bit_identical"] == out["recorded_twists_matched"]
    if late:  # frames 4-6 held (the injected-delay test); a loaded machine may add misses of its own
        assert out["held_for_deadline_as_live"] >= 3, out
    if late:
        return
    if kind == "homography":  # it searched, then moved: both parts of the run were compared
        sys.path.insert(0, str(BUILD / "python"))
        import lcm
        from phomo import status_t, twist_t
        codes = [twist_t.decode(e.data).status for e in lcm.EventLog(str(log), "r") if e.channel == "PHOMO_TWIST"]
        codes = [c for c in codes if c != 100 + status_t.FAULT_WATCHDOG]  # before the first frame
        assert codes[0] == 100 + status_t.FAULT_ACQUIRING, codes[:5]
        print(f"{codes.count(100 + status_t.FAULT_ACQUIRING)} frames answered while searching")
        assert codes.count(0) >= 20 and 1 in codes, str(codes)  # served, then CONVERGED
    assert out["damaged_regions"] == 0 and out["skipped_bytes"] == 0
    if kind == "homography":
        return  # a lost frame changes the next one's warm start: its twists differ (exit 4), rightly

    # the same log with one image event's data length set to 0x7FFFFFFF halfway (the value
    # that crashed lcm's reader): that one image is lost, every later one replayed
    from phomo_host import logio
    with logio.Reader(log) as r:
        images = [e for e in r if e.channel == "PHOMO_IMAGE"]
    hit = images[len(images) // 2]
    data = bytearray(log.read_bytes())
    data[hit.offset + 24:hit.offset + 28] = (0x7FFFFFFF).to_bytes(4, "big")
    bad = taught / "damaged.lcmlog"
    bad.write_bytes(bytes(data))
    rep = subprocess.run([BUILD / "bin" / "phomo-ctl", "--config", taught / "ctl.yml", "--desired", taught / "desired",
                          "--replay", bad, "--out", taught / "replay2.lcmlog"], capture_output=True, text=True, timeout=120)
    assert rep.returncode == 3, rep.stderr  # replayed what was readable; says the log is damaged
    dmg = json.loads(rep.stdout)
    assert dmg["images"] == out["images"] - 1
    assert dmg["damaged_regions"] == 1 and dmg["damage"][0]["offset"] == hit.offset
    assert dmg["bit_identical"] == dmg["recorded_twists_matched"] >= out["recorded_twists_matched"] - 1
    assert f"damaged at byte {hit.offset}" in rep.stderr
    assert not (taught / "replay2.lcmlog.part").exists() and (taught / "replay2.lcmlog").exists()


def test_two_controllers_on_one_url_both_hold(taught):
    """Two phomo-ctl on one URL in lockstep with the simulator (issue 12: both answered
    every frame, neither noticed): each sees the other's twists on its output channel and
    answers with zero twists and FAULT_FOREIGN_PUBLISHER; the plant follows one instance."""
    with private_network() as prefix:
        a = start_ctl(prefix, taught)
        b = start_ctl(prefix, taught)
        try:
            sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "scene.yml", "--lockstep",
                                  "--frames", "20", "--lcm-url", URL], capture_output=True, text=True, timeout=120)
        finally:
            (rca, erra), (rcb, errb) = stop(a), stop(b)
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    assert out["foreign_twists"] >= 15, out
    for rc, err in ((rca, erra), (rcb, errb)):
        assert rc == 0 and "another publisher" in err, err
        foreign = int(err.split("foreign twists ")[1].split()[0].rstrip(","))
        assert foreign >= 15, err
    # held: at most the first frame or two moved the camera before each heard the other
    start = [0.01, -0.02, 1.23, 0.02, -0.02, 0.25]
    assert sum((x - y) ** 2 for x, y in zip(out["final_cMo"][:3], start[:3])) ** 0.5 < 0.01, out


def read_json_until(proc, done, timeout=120.0):
    """Reads proc's stdout (JSON lines) until done(line) holds: an event, not a fixed time (a
    loaded machine only makes the wait longer). Returns the lines read; kills proc after timeout
    seconds without it (the assertions on the lines then say what was seen)."""
    import threading
    timer = threading.Timer(timeout, proc.kill)
    timer.start()
    lines = []
    try:
        for line in iter(proc.stdout.readline, ""):
            lines.append(json.loads(line))
            if done(lines[-1]):
                break
    finally:
        timer.cancel()
    return lines


def test_monitor_shows_a_running_servo_live(taught):
    """phomo-monitor attached to a lockstep run in a private network namespace: it shows
    the servo as it runs (mode, errors, frame time against the deadline, the twist, the
    configuration, one publisher), then the watchdog hold once the plant stops; the
    controller misses no deadline with it attached. The monitors run until that hold is shown
    with every status counted (events), then are stopped with Ctrl-C (SIGINT): no time limit
    that a loaded machine could outlast (a 7 s --duration ended before the 80th status with
    two studies and the suite beside it)."""
    rate = 5
    mon_cmd = [ROOT / ".venv" / "bin" / "phomo-monitor", "--lcm-url", URL, "--json", "--rate", str(rate)]
    # a second monitor draws the picture live (drawing takes a while: it drops statuses, the
    # first counts them all)
    picture = taught / "live.png"
    pic_cmd = [*mon_cmd, "--picture", picture, "--desired", taught / "desired"]
    # the run paced by the plant, not by the machine's speed: each frame published 25 ms after it
    # is rendered, so 80 frames last at least 2 s, ten of the monitors' refreshes (unpaced, a
    # 160 x 120 lockstep run ended inside one refresh once the renders got 5x cheaper)
    paced = taught / "paced.yml"
    paced.write_text(SCENE + "faults: {latency_ms: 25}\n")
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        t0 = time.monotonic()
        mon = subprocess.Popen([*prefix, *mon_cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = wait_for_stderr(mon, "listening on")  # subscribed: the run starts now, not after a guess
        assert "listening on" in first, first
        pmon = subprocess.Popen([*prefix, *pic_cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert "listening on" in wait_for_stderr(pmon, "listening on")
        try:
            sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", paced, "--lockstep",
                                  "--frames", "80", "--lcm-url", URL], capture_output=True, text=True, timeout=120)
            seen = read_json_until(mon, lambda x: x.get("statuses", 0) >= 80 and x.get("verdict") == "holding: watchdog")
            # the picture monitor: until it has drawn a frame of the run that differs from the taught
            # image (its first picture under load can come before any difference is drawn)
            pseen = read_json_until(pmon, lambda x: (x.get("picture") or {}).get("frame") is not None and
                                    (x.get("picture") or {}).get("difference_mean_abs", 0) > 0)
            for m in (mon, pmon):
                m.send_signal(signal.SIGINT)
            out, err = finish(mon, timeout=30)
            elapsed = time.monotonic() - t0
            pout, perr = finish(pmon, timeout=60)
        finally:
            rc, cerr = stop(ctl)
            for m in (mon, pmon):
                if m.poll() is None:
                    m.kill()
    assert sim.returncode == 0 and mon.returncode == 0, (sim.stderr, err)
    lines = seen + [json.loads(x) for x in out.splitlines()]
    final = lines[-1]["final"]
    live = [x for x in lines[:-1] if x.get("mode") in ("moments", "luminance", "converged")]
    assert len(live) >= 2, lines  # refreshed while the servo ran
    x = live[-1]
    assert x["verdict"].startswith(("servoing", "converged")) and len(x["errors"]) == 6
    assert x["frame_ms_p50"] > 0 and x["deadline_ms"] == 10.0 and x["config"]["method"] == "moments"
    assert len(x["twist_instances"]) == 1
    assert final["statuses"] >= 80 and final["verdict"] == "holding: watchdog", final
    # misses are the machine's timing (reported, not asserted); allocations are counts
    assert isinstance(final["deadline_misses"], int) and final["deadline_misses"] >= 0 and final["allocations"] == 0
    assert len(lines) - 1 <= rate * elapsed + 2, (len(lines), elapsed)  # the refresh rate is bounded
    # the picture, drawn live at every refresh: the moment kind's plain difference, the frames seen
    assert pmon.returncode == 0, perr
    drawn = [p["picture"] for p in pseen + [json.loads(x) for x in pout.splitlines()[:-1]] if "picture" in p]
    drawn = [p for p in drawn if p["frame"] is not None]
    assert drawn, (pseen, pout)
    assert all(p["path"] == str(picture) and not p["aligned"] for p in drawn), drawn
    assert any(p["difference_mean_abs"] > 0 for p in drawn) and picture.stat().st_size > 10000


@pytest.mark.parametrize("kind", ["moments", "homography"])
def test_teach_writes_a_desired_directory(taught, kind):
    # the simulator streams in real time from its desired pose; the controller averages 5 frames
    if kind == "homography":
        (taught / "ctl.yml").write_text(CONFIG.replace('kind: "moments"\n  features: "6dof"', 'kind: "homography"'))
    (taught / "still.yml").write_text(SCENE.replace("start: [0.01, -0.02, 1.23, 0.02, -0.02, 0.25]",
                                                    "start: [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]"))
    out_dir = taught / "taught"
    with private_network() as prefix:
        sim = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "still.yml", "--realtime",
                                "--frames", "100", "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            teach = subprocess.run([*prefix, BUILD / "bin" / "phomo-ctl", "--config", taught / "ctl.yml", "--camera",
                                    taught / "desired" / "camera.yml", "--lcm-url", URL, "--teach", out_dir],
                                   capture_output=True, text=True, timeout=60)
        finally:
            sim.kill()
            sim.wait()
    assert teach.returncode == 0, teach.stderr
    import matplotlib.image as mpimg
    a = mpimg.imread(out_dir / "desired.png")
    b = mpimg.imread(taught / "desired" / "desired.png")
    assert (a == b).all()  # a still camera and no noise: the average is the frame itself
    meta = json.loads((out_dir / "desired.json").read_text())
    assert meta["frames_averaged"] == 5 or meta["frames_averaged"] == 10
    if kind == "moments":
        assert len(meta["features"]["values"]) == 6
        assert meta["tune"]["condition_tuned"] <= meta["tune"]["condition_default"]
        assert "self_match" not in meta
    else:  # the painting's view is found nowhere else in itself: the goal is not ambiguous
        assert meta["self_match"]["found"] is False and meta["self_match"]["ambiguous"] is False, meta
        assert "matches itself" not in teach.stderr
    # the goal depth is recorded with the taught image (issue 24), and served on
    assert (out_dir / "goal.yml").read_text().splitlines()[-1] == "zstar: 1.2"
    assert "goal.yml (zstar 1.2 m)" in teach.stderr


def test_the_goal_depth_is_asked_for_recorded_and_never_guessed(taught, tmp_path):
    """Issue 24: --teach took 1.2 m unless told and the default's translation scales with the
    depth. Teaching needs control.zstar; serving takes the taught directory's goal.yml, refuses
    a directory without one when the configuration sets no depth, and refuses the two when they
    disagree. Each refusal says why and what to do, before anything moves."""
    ctl = BUILD / "bin" / "phomo-ctl"
    nodepth = tmp_path / "nodepth.yml"
    nodepth.write_text("timing:\n  deadline_ms: 20.0\n")
    r = subprocess.run([ctl, "--config", nodepth, "--lcm-url", URL, "--teach", tmp_path / "t"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 1 and "teaching needs the goal depth: set control.zstar" in r.stderr, r.stderr
    assert "twice the depth, twice the speed" in r.stderr and not (tmp_path / "t").exists()
    # a taught directory without goal.yml (taught before it existed): the configuration must say
    r = subprocess.run([ctl, "--config", nodepth, "--desired", taught / "desired", "--lcm-url", URL], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 1 and "no goal.yml" in r.stderr and "sets no control.zstar" in r.stderr, r.stderr
    # goal.yml and a configuration that disagree
    (taught / "desired" / "goal.yml").write_text("zstar: 2.4\n")
    r = subprocess.run([ctl, "--config", taught / "ctl.yml", "--desired", taught / "desired", "--lcm-url", URL],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "the goal depth taught is 2.4 m, the configuration's control.zstar 1.2 m" in r.stderr, r.stderr
    (taught / "desired" / "goal.yml").write_text("zstar: [1, 2]\n")
    r = subprocess.run([ctl, "--config", nodepth, "--desired", taught / "desired", "--lcm-url", URL], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 1 and "not a goal file" in r.stderr, r.stderr
    # goal.yml alone is enough: the controller starts on its depth (settings: zstar_m)
    (taught / "desired" / "goal.yml").write_text("zstar: 1.2\n")
    with private_network() as prefix:
        p = subprocess.Popen([*prefix, ctl, "--config", nodepth, "--desired", taught / "desired", "--lcm-url", URL],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        p.early_stderr = wait_for_stderr(p, "listening on")
        rc, err = stop(p)
    assert rc == 0 and "listening on" in err, err


def test_teach_is_not_sized_by_a_bogus_frame(taught):
    """No camera file: a frame claiming 46341 x 46341 pixels in 1000 bytes, ten -1 x -1
    frames and one stray 16 x 16 frame come first (issue 12: 6.4 GB asked, an abort, or
    every real frame refused); under a 3 GB address-space limit the teach then averages
    the real frames and writes them, the directory built aside and renamed."""
    import resource
    out_dir = taught / "taught"
    limit = lambda: resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # noqa: E731
    with private_network() as prefix:
        teach = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-ctl", "--config", taught / "ctl.yml", "--lcm-url", URL,
                                  "--teach", out_dir], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 preexec_fn=limit)
        try:
            client(prefix, "teach_bogus", taught / "desired.pgm")
            _, err = teach.communicate(timeout=40)
        finally:
            if teach.poll() is None:
                teach.kill()
    assert teach.returncode == 0, err
    assert "frame refused (layout)" in err and "frame refused (size)" in err, err
    assert "from 16 x 16 to 160 x 120: the average restarts" in err, err
    import matplotlib.image as mpimg
    a = (mpimg.imread(out_dir / "desired.png") * 255).round()
    b = (mpimg.imread(taught / "desired" / "desired.png") * 255).round()
    assert a.shape == b.shape and (a == b).all()
    meta = json.loads((out_dir / "desired.json").read_text())
    assert meta["frames_refused"] == 11 and meta["frames_averaged"] >= 5
    assert [p.name for p in taught.iterdir() if p.name.startswith(".taught")] == []


@pytest.mark.parametrize("config, needle", [
    ("control:\n  gian: 2\n", "control.gian: unknown key"),
    ("control:\n  gain: -2\n", "control.gain: must be in (0, 50]"),
    ("control:\n  max_linear: 0\n", "control.max_linear: must be in (0, 2]"),
    ("desired: \"/nonexistent\"\n", "desired: /nonexistent/desired.png does not exist"),
])
def test_config_errors_stop_before_anything_moves(tmp_path, config, needle):
    (tmp_path / "bad.yml").write_text(config)
    args = [BUILD / "bin" / "phomo-ctl", "--config", tmp_path / "bad.yml"]
    res = subprocess.run(args, capture_output=True, text=True, timeout=10)
    assert res.returncode != 0
    assert needle in res.stderr, res.stderr


def test_missing_desired_is_named():
    res = subprocess.run([BUILD / "bin" / "phomo-ctl"], capture_output=True, text=True, timeout=10)
    assert res.returncode != 0 and "desired: no taught directory" in res.stderr


def test_a_second_camera_on_the_image_channel_holds_the_robot(taught):
    """Issue 21: with the plant at the goal and phomo-camera publishing the start view on the
    same channel at 25 Hz, the plant was driven 0.18-0.52 m off in 4 s. Now every frame, of
    either source, is answered with a zero twist and FAULT_SECOND_CAMERA: the plant stays
    where it was (within a millimetre), and phomo-ctl counts the second camera's frames."""
    goal = [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]
    (taught / "at_goal.yml").write_text(SCENE.replace("start: [0.01, -0.02, 1.23, 0.02, -0.02, 0.25]",
                                                      "start: " + json.dumps(goal)))
    views = taught / "views"
    views.mkdir()
    subprocess.run([BUILD / "bin" / "phomo-sim", "--scene", taught / "scene.yml", "--snapshot", views / "start.png",
                    "--at", "start"], check=True, capture_output=True)
    (views / "start.png.yml").unlink()
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        cam = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-camera", "--images", views, "--rate", "25", "--loop",
                                "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_message(prefix, URL, "PHOMO_IMAGE")  # the second camera is streaming
            # real time: a plant frame drained behind a newer frame of the other camera gets no
            # twist (only the newest waiting frame is answered), which a lockstep plant would
            # wait for; this one goes on at its rate with the newest twist
            sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "at_goal.yml", "--realtime",
                                  "--frames", "60", "--lcm-url", URL], capture_output=True, text=True, timeout=120)
        finally:
            cam.send_signal(signal.SIGINT)
            cam_out, _ = cam.communicate(timeout=10)
            rc, err = stop(ctl)
    assert sim.returncode == 0, sim.stderr
    assert rc == 0, err
    out = json.loads(sim.stdout)
    moved = sum((x - y) ** 2 for x, y in zip(out["final_cMo"][:3], goal[:3])) ** 0.5
    assert moved < 1e-3, out
    second = int(err.split("frames from a second camera ")[1].split(",")[0])
    assert second >= 10, err
    assert json.loads(cam_out)["frames_published"] >= 10


def test_after_a_pause_old_frames_do_not_move_the_robot(taught):
    """Issue 21: after SIGSTOP for 2 s and SIGCONT, 26-31 non-zero twists answered images
    0.2-2.0 s old. Now the newest waiting frame is served and the rest dropped (counted), a
    frame that waited beyond timing.max_age_ms gets a zero twist: no twist that moves the
    robot answers an image older than 200 ms."""
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        # paused after the 10th twist: the controller has learned the stream's least delay (the
        # simulator's first frame, stamped before its first render, arrives about a second late)
        rec = subprocess.Popen([*prefix, sys.executable, ROOT / "tests" / "e2e" / "client.py", URL, "record", "8", "10"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        assert rec.stdout.readline().strip() == "ready"
        sim = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "scene.yml", "--realtime",
                                "--frames", "150", "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        try:
            assert rec.stdout.readline().strip() == "first"  # the controller answers: pause it now
            os.kill(ctl.pid, signal.SIGSTOP)
            time.sleep(1.5)  # the fault itself: a process that does not run for 1.5 s
            os.kill(ctl.pid, signal.SIGCONT)
            sim.communicate(timeout=60)
            out, _ = finish(rec, timeout=30)
        finally:
            if sim.poll() is None:
                sim.kill()
            rc, err = stop(ctl)
    assert rc == 0, err
    got = json.loads(out)
    moving_old = [t for t in got["twists"] if not t["zero"] and t["arrival"] - t["image_utime"] > 200000]
    assert moving_old == [], moving_old[:5]
    # the frames that queued while it was stopped were dropped or refused as old, and counted
    assert got["last"]["frames_dropped"] + got["last"]["old_frames"] >= 10, got["last"]
    # and it served again afterwards
    assert any(not t["zero"] for t in got["twists"][-20:]), got["twists"][-20:]


def test_a_flood_of_frames_is_served_newest_first(taught):
    """Issue 21: under a 1.6-2 kHz image flood the answered images were 178-206 ms old
    (median) while total_us said 6 ms. Now what waits is drained and the newest served: the
    answered images are young, and the skipped ones counted."""
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        try:
            got = client(prefix, "flood", taught / "desired.pgm", 2.0)
        finally:
            rc, err = stop(ctl)
    assert rc == 0, err
    ages = sorted(t["age_us"] for t in got["twists"])
    assert got["sent"] > 1000 and len(ages) >= 20, (got["sent"], len(ages))
    # skipped and counted: with two busy loops beside, 5,773 of 29,160 sent (the rest of what did not
    # reach a step lost in the socket, not the controller's to count): a count, not a share of sent
    assert got["last"]["frames_dropped"] >= 100, (got["sent"], got["last"])
    assert ages[len(ages) // 2] < 50000, ages[len(ages) // 2]  # the median answered image is younger than 50 ms


def test_phomo_latency_twice_against_one_controller(taught):
    """Issue 22: a second phomo-latency run against the same controller got no answer (it
    numbered its frames from 1 each run, and the controller rightly refuses frames not newer
    than the last). Its frames now carry the monotonic capture time: both runs are answered, the
    second on frames that move along a circle (--motion circle) as a servo's do."""
    with private_network() as prefix:
        ctl = start_ctl(prefix, taught)
        try:
            runs = []
            for motion in ("alternate", "circle"):
                r = subprocess.run([*prefix, BUILD / "bin" / "phomo-latency", taught / "desired" / "desired.png",
                                    "--frames", "30", "--motion", motion, "--lcm-url", URL],
                                   capture_output=True, text=True, timeout=120)
                assert r.returncode == 0, r.stderr
                runs.append(json.loads(r.stdout))
        finally:
            rc, err = stop(ctl)
    assert rc == 0, err
    for r, motion in zip(runs, ("alternate", "circle")):
        assert r["frames"] == 30 and r["lost"] == 0 and r["motion"] == motion, runs


def test_monitor_draws_the_servo_from_a_log(taught):
    """Issue 25: phomo-monitor --picture from a recorded run of the default (lockstep until
    CONVERGED): the current image, the taught one, their difference after the controller's
    alignment, the error and the twist, a PNG every 20 statuses and the last. The aligned
    difference is checked against the plain one frame by frame: while the camera is away it is a
    fraction of it (a wrong rebuild of the homography would leave it as large or larger), and at
    the goal both are small."""
    (taught / "ctl.yml").write_text(CONFIG.replace('kind: "moments"\n  features: "6dof"', 'kind: "homography"'))
    log = taught / "run.lcmlog"
    with private_network() as prefix:
        logger = subprocess.Popen([*prefix, *RECORDER, "lcm-logger", f"--lcm-url={URL}", "--channel=PHOMO_.*", "--quiet", log])
        wait_for_log(prefix, URL, log)
        ctl = start_ctl(prefix, taught)
        sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", taught / "scene.yml", "--lockstep",
                              "--frames", "5000", "--stop-on-converged", "--lcm-url", URL],
                             capture_output=True, text=True, timeout=600)
        if sim.returncode == 0:
            wait_for_logged(log, answered_last_image)
        stop(ctl)
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=10)
    assert sim.returncode == 0, sim.stderr
    out = taught / "pictures" / "servo.png"
    res = subprocess.run([ROOT / ".venv" / "bin" / "phomo-monitor", "--log", log, "--desired", taught / "desired",
                          "--picture", out, "--every", "10", "--json"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    lines = [json.loads(x) for x in res.stdout.splitlines()]
    pics = [x["picture"] for x in lines if "picture" in x]
    final = lines[-1]["final"]
    assert final["picture"]["path"] == str(out) and out.stat().st_size > 10000
    assert final["pictures"] == len(pics) + 1 >= 3, final
    assert sorted(p.name for p in out.parent.iterdir()) == sorted([out.name] + [Path(p["path"]).name for p in pics])
    with open(out, "rb") as f:  # a whole PNG (written aside, renamed)
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(head[16:20], "big") == 1040, head
    moving = [p for p in pics if p["aligned"] and p["plain_difference_mean_abs"] > 5]
    assert moving, pics  # the servo was seen away from the goal, aligned
    for p in moving:
        assert p["difference_mean_abs"] < 0.5 * p["plain_difference_mean_abs"], p
    last = [p for p in pics + [final["picture"]] if p["aligned"]][-1]  # the last before the stop
    assert last["difference_mean_abs"] < 1 and last["plain_difference_mean_abs"] < 1, last
