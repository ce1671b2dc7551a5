"""make install PREFIX=... (issue 14): the installed tree works on its own and names nothing
of the build tree. The prefix is installed, then moved elsewhere, and used from there: a
consumer project builds against the core with find_package(phomo) and with pkg-config, the
installed message types encode a twist as phomo's own do (a driver's build), the installed phomo-sim renders a natural texture from its installed assets, phomo-ctl starts,
and the systemd unit names the installed binary."""
import os
import re
import shutil
import subprocess

import pytest
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
CONSUMER = ROOT / "tests" / "install" / "consumer"
TOOLS = ["phomo-ctl", "phomo-camera", "phomo-moments", "phomo-tune", "phomo-bench", "phomo-latency", "phomo-study",
         "phomo-sim"]


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    assert r.returncode == 0, f"{cmd}: rc {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


def clean_env():
    # nothing of the build tree on any search path
    return {k: v for k, v in os.environ.items()
            if k not in ("PHOMO_BUILD", "PHOMO_ASSETS", "PYTHONPATH", "CMAKE_PREFIX_PATH", "PKG_CONFIG_PATH")}


def test_installed_tree_is_complete_relocatable_and_self_contained(tmp_path):
    first = tmp_path / "first"
    run(["cmake", "--install", BUILD, "--prefix", first])
    unit = (first / "lib" / "systemd" / "system" / "phomo-ctl.service").read_text()
    assert f'ExecStart="{first}/bin/phomo-ctl" --config /etc/phomo/ctl.yml' in unit
    prefix = tmp_path / "moved" / "opt-phomo"
    prefix.parent.mkdir()
    shutil.move(first, prefix)  # from here on the tree is used where it was not installed

    for t in TOOLS:
        assert (prefix / "bin" / t).is_file(), t
    # the installed unit names the prefix it was installed to; the moved phomo-ctl prints the
    # unit for where it is now (issue 24), and that one verifies
    unit = run([prefix / "bin" / "phomo-ctl", "--print-systemd-unit"], env=clean_env()).stdout
    assert f'ExecStart="{prefix}/bin/phomo-ctl" --config /etc/phomo/ctl.yml' in unit and str(first) not in unit
    moved_unit = tmp_path / "phomo-ctl.service"
    moved_unit.write_text(unit)
    if shutil.which("systemd-analyze"):
        r = subprocess.run(["systemd-analyze", "verify", str(moved_unit)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
    for f in ["include/phomo/servo.hpp", "include/phomo/moments.hpp", "include/phomo/lcmtypes/phomo/twist_t.hpp",
              "include/phomo/lcmtypes/bot_core/image_t.hpp", "lib/libphomo_core.a", "lib/cmake/phomo/phomoConfig.cmake",
              "lib/cmake/phomo/phomoConfigVersion.cmake", "lib/cmake/phomo/phomoTargets.cmake",
              "lib/pkgconfig/phomo.pc", "share/phomo/lcmtypes/phomo_twist_t.lcm", "share/phomo/assets/gravel.pgm"]:
        assert (prefix / f).is_file(), f
    # the core's package needs Eigen and nothing else of phomo's dependencies
    targets = "".join(p.read_text() for p in (prefix / "lib" / "cmake" / "phomo").glob("phomoTargets*.cmake"))
    links = re.findall(r'INTERFACE_LINK_LIBRARIES "([^"]*)"', targets)
    assert links == ["Eigen3::Eigen"], links

    # nothing installed names the build tree or the source tree
    needles = [str(BUILD.resolve()).encode(), str(ROOT.resolve()).encode()]
    for p in prefix.rglob("*"):
        if p.is_file():
            data = p.read_bytes()
            for n in needles:
                assert n not in data, f"{p.relative_to(prefix)} names {n.decode()}"

    env = clean_env()
    # a consumer that needs only the core: CMake package ...
    cb = tmp_path / "consumer-cmake"
    run(["cmake", "-S", CONSUMER, "-B", cb, "-G", "Ninja", f"-DCMAKE_PREFIX_PATH={prefix}"], env=env)
    run(["cmake", "--build", cb], env=env)
    assert run([cb / "consumer"], env=env).stdout.strip().endswith("ok")
    # ... and pkg-config
    env_pc = dict(env, PKG_CONFIG_PATH=str(prefix / "lib" / "pkgconfig"))
    flags = run(["pkg-config", "--cflags", "--libs", "phomo"], env=env_pc).stdout.split()
    assert (prefix / "include").resolve() in [Path(f[2:]).resolve() for f in flags if f.startswith("-I")], flags
    exe = tmp_path / "consumer-pc"
    run(["g++", "-std=c++17", "-O1", CONSUMER / "main.cpp", "-o", exe, *flags], env=env_pc)
    assert run([exe], env=env).stdout.strip().endswith("ok")

    # a robot driver's side: the installed message types over the system's LCM encode the
    # twist byte for byte as phomo's own (Python) types do
    db = tmp_path / "driver"
    run(["cmake", "-S", ROOT / "tests" / "install" / "driver", "-B", db, "-G", "Ninja", f"-DCMAKE_PREFIX_PATH={prefix}"],
        env=env)
    run(["cmake", "--build", db], env=env)
    fp_line, hex_line = run([db / "driver"], env=env).stdout.split()[1:3]
    sys.path.insert(0, str(BUILD / "python"))
    from phomo import twist_t
    t = twist_t()
    t.utime, t.frame_id, t.linear, t.angular, t.instance = 123, "camera", [0.25, 0.0, 0.0], [0.0, 0.0, -0.5], 42
    assert hex_line == t.encode().hex()
    assert bytes.fromhex(fp_line) == t._get_packed_fingerprint()

    # the installed tools run outside the build tree, from another directory
    work = tmp_path / "work"
    work.mkdir()
    for t in TOOLS:
        v = run([prefix / "bin" / t, "--version"], env=env, cwd=work)
        assert v.stdout.strip() == f"{t} 0.4.0", v.stdout
    scene = work / "gravel.scene.yml"
    scene.write_text("camera: {width: 160, height: 120, fovy: 45}\n"
                     "target: {generator: gravel, width: 1.0, height: 0.8, pixels: 512}\n"
                     "poses:\n  desired: [0, 0, 1, 0, 0, 0]\n  start: [0.01, 0, 1, 0, 0, 0]\n")
    run([prefix / "bin" / "phomo-sim", "--scene", scene, "--snapshot", work / "g.png", "--at", "desired"], env=env,
        cwd=work)
    assert (work / "g.png").stat().st_size > 1000 and (work / "g.png.yml").is_file()
    # without its assets the simulator names where it looked
    shutil.rmtree(prefix / "share" / "phomo" / "assets")
    r = subprocess.run([prefix / "bin" / "phomo-sim", "--scene", scene, "--snapshot", work / "h.png"], env=env,
                       cwd=work, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and str(prefix / "share" / "phomo" / "assets") in r.stderr, r.stderr


def test_a_prefix_with_spaces_installs_and_its_unit_verifies(tmp_path):
    """Issue 21: make install PREFIX="/x/inst dir" split the prefix (nothing installed) and the
    unit's unquoted ExecStart failed systemd-analyze verify."""
    prefix = tmp_path / "inst dir" / "phomo prefix"
    # the build's own settings, so that make's build step finds nothing to do
    cache = (BUILD / "CMakeCache.txt").read_text()
    werror = re.search(r"^PHOMO_WERROR:\w+=(\S+)", cache, re.M).group(1)
    run(["make", "-C", ROOT, "install", f"BUILD={BUILD}", f"PREFIX={prefix}", f"WERROR={werror}"])
    ctl = prefix / "bin" / "phomo-ctl"
    assert ctl.is_file()
    assert run([ctl, "--version"], env=clean_env()).stdout.strip() == "phomo-ctl 0.4.0"
    unit = prefix / "lib" / "systemd" / "system" / "phomo-ctl.service"
    assert f'ExecStart="{ctl}" --config' in unit.read_text()
    if shutil.which("systemd-analyze") is None:
        pytest.fail("systemd-analyze is needed to verify the unit (Debian: systemd)")
    r = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    # the check can fail: the same unit with the path unquoted does not verify
    bad = tmp_path / "unquoted.service"
    bad.write_text(unit.read_text().replace(f'"{ctl}"', str(ctl)))
    r = subprocess.run(["systemd-analyze", "verify", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "not executable" in r.stderr, r.stderr
