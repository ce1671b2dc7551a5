"""phomo-camera from the outside, in a private network namespace: an image directory and
a video file it records itself go out on PHOMO_IMAGE as bot_core.image_t, pixel for pixel,
with sequence numbers, monotonic capture times and the rate asked; bad sources are named."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from netns import finish, private_network  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
TOOL = BUILD / "bin" / "phomo-camera"

LISTEN = """
import json, select, sys, time, hashlib
import lcm
from bot_core import image_t
lc = lcm.LCM(sys.argv[1])
got = []
def on(c, d):
    m = image_t.decode(d)
    md = {x.key: int.from_bytes(bytes(x.value), "little") for x in m.metadata}
    got.append({"w": m.width, "h": m.height, "fmt": m.pixelformat, "stride": m.row_stride, "seq": md.get("seq"),
                "source": md.get("source"),
                "utime": m.utime, "data": bytes(m.data).hex()})
lc.subscribe("PHOMO_IMAGE", on)
# listens until told on stdin how many frames were published and has heard them all (or a
# bounded time passes: a frame lost on the way is then seen missing by the test)
end = time.time() + float(sys.argv[2])
want = None
print("ready", flush=True)
while time.time() < end and (want is None or len(got) < want):
    r = select.select([lc.fileno()] + ([sys.stdin] if want is None else []), [], [], 0.05)[0]
    if lc.fileno() in r:
        lc.handle()
    if sys.stdin in r:
        want = int(sys.stdin.readline())
print(json.dumps(got))
"""


def frames(n=6, w=64, h=48, depth=np.uint8):
    v, u = np.mgrid[0:h, 0:w]
    full = 255 if depth == np.uint8 else 65535
    return [((np.sin(0.2 * u + k) * np.cos(0.15 * v) + 1) * 0.5 * full).astype(depth) for k in range(n)]


def publish_and_listen(tmp_path, args, seconds=60.0):
    script = tmp_path / "listen.py"
    script.write_text(LISTEN)
    env = dict(os.environ, PYTHONPATH=str(BUILD / "python"))
    with private_network() as prefix:
        sub = subprocess.Popen([*prefix, sys.executable, script, URL, str(seconds)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, env=env)
        assert sub.stdout.readline().strip() == "ready"  # subscribed: frames from now on are queued for it
        cam = subprocess.run([*prefix, TOOL, *map(str, args), "--lcm-url", URL], capture_output=True, text=True,
                             timeout=60)
        summary = json.loads(cam.stdout) if cam.returncode == 0 else {}
        out, _ = finish(sub, f"{summary.get('frames_published', 0)}\n", timeout=seconds + 30)
    assert cam.returncode == 0, cam.stderr
    return summary, json.loads(out)


def test_image_directory_then_the_video_it_recorded(tmp_path):
    d = tmp_path / "imgs"
    d.mkdir()
    imgs = frames()
    for k, a in enumerate(imgs):
        Image.fromarray(a).save(d / f"f{k:03d}.png")
    (d / "notes.txt").write_text("not an image")
    summary, got = publish_and_listen(tmp_path, ["--images", d, "--rate", "25", "--save-video", tmp_path / "v.avi"])
    assert summary["frames_read"] == 6 and summary["frames_published"] == 6 and summary["frames_dropped"] == 0
    assert [g["seq"] for g in got] == list(range(6))
    # every frame carries the publisher's id (phomo-ctl serves one source), the one it printed
    assert len({g["source"] for g in got}) == 1 and f'{got[0]["source"]:016x}' == summary["source_id"]
    assert all(g["w"] == 64 and g["h"] == 48 and g["fmt"] == 1497715271 and g["stride"] == 64 for g in got)  # GRAY
    for g, a in zip(got, imgs):
        assert bytes.fromhex(g["data"]) == a.tobytes()  # pixel for pixel
    dt = np.diff([g["utime"] for g in got]) / 1e6
    assert (dt > 0).all() and abs(np.median(dt) - 0.04) < 0.01, dt  # monotonic, at the rate asked
    assert (tmp_path / "v.avi").stat().st_size > 1000
    # the recorded video, played back
    summary, got = publish_and_listen(tmp_path, ["--video", tmp_path / "v.avi", "--rate", "50"])
    assert summary["frames_published"] == 6 and len(got) == 6
    assert all(g["w"] == 64 and g["h"] == 48 for g in got)
    first = np.frombuffer(bytes.fromhex(got[0]["data"]), np.uint8)
    gray = first.reshape(48, -1)[:, ::3] if got[0]["fmt"] != 1497715271 else first.reshape(48, 64)
    assert np.abs(gray.astype(int) - imgs[0].astype(int)).mean() < 8  # MJPG: lossy, but the same picture


def test_sixteen_bit_and_colour_frames_keep_their_format(tmp_path):
    d = tmp_path / "imgs16"
    d.mkdir()
    a16 = frames(2, depth=np.uint16)
    for k, a in enumerate(a16):
        Image.fromarray(a).save(d / f"a{k}.png")
    rgb = np.stack([frames(1)[0]] * 3, axis=-1)
    rgb[..., 0] = 0
    Image.fromarray(rgb).save(d / "b0.png")
    summary, got = publish_and_listen(tmp_path, ["--images", d, "--rate", "20"])
    assert summary["frames_published"] == 3
    le16 = [g for g in got if g["fmt"] == 909199180]
    bgr = [g for g in got if g["stride"] == 3 * 64]
    assert len(le16) == 2 and bytes.fromhex(le16[0]["data"]) == a16[0].astype("<u2").tobytes()
    assert len(bgr) == 1 and np.frombuffer(bytes.fromhex(bgr[0]["data"]), np.uint8).reshape(48, 64, 3)[..., 2].max() == 0


@pytest.mark.parametrize("args, needle", [
    ([], "give one source"),
    (["--images", "/nonexistent"], "not a directory"),
    (["--video", "/nonexistent.avi"], "no such video file"),
    (["--images", "/tmp", "--video", "x"], "give one source"),
    (["--images", "/tmp", "--rate", "-3"], "--rate"),
])
def test_bad_sources_are_named(args, needle, tmp_path):
    res = subprocess.run([TOOL, *args], capture_output=True, text=True, timeout=20)
    assert res.returncode in (1, 2) and needle in res.stderr, res.stderr


def run_camera(args, timeout=60):
    """phomo-camera on loopback only; its exit code, summary (or None) and stderr."""
    with private_network() as prefix:
        res = subprocess.run([*prefix, TOOL, *map(str, args), "--lcm-url", URL], capture_output=True, text=True,
                             timeout=timeout)
    try:
        summary = json.loads(res.stdout)
    except json.JSONDecodeError:
        summary = None
    return res.returncode, summary, res.stderr


def test_a_directory_of_only_bad_files_is_an_error_not_a_spin(tmp_path):
    """Issue 21: with --loop it spun for ever (millions of failed reads, nothing said); without,
    it exited 0 having published nothing. Now each bad file is named, and a pass that reads
    nothing ends the run with exit 1 (the timeout of the call is the hang detector)."""
    d = tmp_path / "bad"
    d.mkdir()
    (d / "a.png").write_bytes(b"not a png at all")
    (d / "b.pgm").write_bytes(b"P5\n64 48\n255\n")  # header, no pixels
    for loop in ([], ["--loop"]):
        code, summary, err = run_camera(["--images", d, "--rate", "100", *loop], timeout=30)
        assert code == 1, (loop, err)
        assert "a.png" in err and "b.pgm" in err, err
        assert summary["frames_published"] == 0 and summary["read_failures"] == 2, summary
        assert "no readable image" in summary["error"]


def test_a_bad_file_among_good_ones_is_named_and_skipped(tmp_path):
    d = tmp_path / "mixed"
    d.mkdir()
    for k, a in enumerate(frames(3)):
        Image.fromarray(a).save(d / f"f{k}.png")
    # a header announcing 65535 x 65535 pixels: OpenCV refuses it (it aborted the directory)
    (d / "f1b.pgm").write_bytes(b"P5\n65535 65535\n255\n" + bytes(100))
    # no --rate: a paced camera drops a frame a whole period late, which a busy machine makes
    # happen (frames_published 2 of 3 under load); the count asked for here is not about speed
    code, summary, err = run_camera(["--images", d])
    assert code == 0, err
    assert "f1b.pgm" in err and summary["frames_published"] == 3 and summary["read_failures"] == 1, (summary, err)


def test_a_frame_too_large_is_refused_with_its_size(tmp_path):
    d = tmp_path / "large"
    d.mkdir()
    Image.fromarray(np.full((1200, 1600), 128, np.uint8)).save(d / "big.png")
    Image.fromarray(frames(1)[0]).save(d / "small.png")
    # unpaced (--rate 0): no frame dropped for lateness (at the default rate a loaded machine read
    # the large PNG late, dropped it as late and never measured its size)
    code, summary, err = run_camera(["--images", d, "--max-frame-mib", "1", "--rate", "0"])
    assert code == 0, err
    assert summary["too_large_frames"] == 1 and summary["frames_published"] == 1, summary
    assert "1600 x 1200 (1920000 bytes)" in err, err


def test_a_video_broken_in_the_middle_is_reported(tmp_path):
    """Issue 21: a corrupt middle stopped the stream at frame 12-18 of 40 with exit 0 and
    read_failures 0."""
    d = tmp_path / "src"
    d.mkdir()
    for k in range(40):
        Image.fromarray(frames(1)[0] if k % 2 else frames(2)[1]).save(d / f"f{k:03d}.png")
    video = tmp_path / "v.avi"
    # the video written as fast as the files are read (--rate 0): paced at 200 Hz, a loaded
    # machine dropped a late frame and the video held 39
    code, saved, err = run_camera(["--images", d, "--rate", "0", "--save-video", video])
    assert code == 0, err
    assert saved["frames_published"] == 40 and saved["frames_dropped"] == 0, saved
    data = bytearray(video.read_bytes())
    mid = len(data) // 3
    data[mid:mid + len(data) // 3] = bytes(len(data) // 3)  # the middle third zeroed
    broken = tmp_path / "broken.avi"
    broken.write_bytes(bytes(data))
    code, summary, err = run_camera(["--video", broken, "--rate", "200"])
    assert code == 1, (summary, err)
    assert "of 40" in summary["error"] and summary["frames_published"] < 40, summary
