"""phomo-ctl's memory at 640x480 with the shipped default (issue 14: 287 MB mapped, all of it
locked, 219 MB resident, most of it image codecs it never used): after 60 served frames of
the default scene, at most 32 MiB locked (mlockall on, the default) and resident, and no
OpenCV among its libraries. The figures are printed."""
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from netns import private_network  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
LIMIT_KB = 32 * 1024


def status_kb(pid):
    text = Path(f"/proc/{pid}/status").read_text()
    return {k: int(v) for k, v in re.findall(r"^(Vm\w+|Rss\w+):\s+(\d+) kB", text, re.M)}


def test_controller_locks_at_most_32_mib_and_links_no_opencv(tmp_path):
    libs = subprocess.run(["ldd", BUILD / "bin" / "phomo-ctl"], capture_output=True, text=True, check=True).stdout
    assert "opencv" not in libs and "gdal" not in libs, libs
    d = tmp_path / "desired"
    d.mkdir()
    subprocess.run([BUILD / "bin" / "phomo-sim", "--snapshot", d / "desired.png", "--at", "desired"], check=True,
                   capture_output=True)
    (d / "desired.png.yml").rename(d / "camera.yml")
    (d / "desired.png.goal.yml").rename(d / "goal.yml")
    with private_network() as prefix:
        ctl = subprocess.Popen([*prefix, BUILD / "bin" / "phomo-ctl", "--desired", d, "--lcm-url", URL],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--lockstep", "--frames", "60", "--lcm-url", URL],
                                 capture_output=True, text=True, timeout=120)
            assert sim.returncode == 0, sim.stderr
            kb = status_kb(ctl.pid)
        finally:
            ctl.send_signal(signal.SIGTERM)
            _, err = ctl.communicate(timeout=10)
    print({k: kb[k] for k in ("VmSize", "VmLck", "VmRSS", "RssAnon", "RssFile", "VmHWM") if k in kb})
    assert "stopped after 60 frames" in err or "stopped after" in err, err
    assert "per-frame path allocations 0" in err, err
    if "mlockall not permitted" in err:  # not root: nothing is locked; what would be is resident
        assert kb["VmHWM"] <= LIMIT_KB, kb
    else:
        assert 0 < kb["VmLck"] <= LIMIT_KB, kb
        assert kb["VmHWM"] <= LIMIT_KB, kb
