"""lcm-spy with phomo's types (issue 14): make lcm-spy-types builds build/java/phomo_lcmtypes.jar
from firmware/lcmtypes; its classes decode what the Python (and so the C++) types encode, with
the same fingerprint, as lcm-spy would show them."""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
LCM_JAR = "/usr/share/java/lcm.jar"


def test_java_types_decode_a_python_twist(tmp_path):
    r = subprocess.run(["cmake", "--build", BUILD, "--target", "phomo_lcm_java"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    jar = BUILD / "java" / "phomo_lcmtypes.jar"
    names = set(zipfile.ZipFile(jar).namelist())
    for c in ("phomo/twist_t.class", "phomo/status_t.class", "phomo/pose_t.class", "bot_core/image_t.class"):
        assert c in names, c
    sys.path.insert(0, str(BUILD / "python"))
    from phomo import twist_t
    t = twist_t()
    t.frame_id, t.instance = "flange", 123456789
    t.linear, t.angular = [0.25, -0.5, 1.0 / 3], [1e-3, -2e-3, 3e-3]
    (tmp_path / "t.bin").write_bytes(t.encode())
    out = subprocess.run(["java", "-cp", f"{LCM_JAR}:{jar}", ROOT / "tests" / "tools" / "java" / "DecodeTwist.java",
                          tmp_path / "t.bin"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = dict(line.split(" ", 1) for line in out.stdout.strip().splitlines())
    assert got["frame_id"] == "flange" and got["instance"] == "123456789"
    assert [float(x) for x in got["linear"].split()] == t.linear
    assert [float(x) for x in got["angular"].split()] == t.angular
    fp = int.from_bytes(t._get_packed_fingerprint(), "big")
    assert int(got["fingerprint"], 16) == fp
