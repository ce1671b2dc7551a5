"""Portable binaries (issue 24): the default build (PHOMO_ARCH x86-64-v2) holds no instruction
beyond that baseline outside the kernels compiled per instruction set and picked at load time
(PHOMO_HOT clones, the moment kernel's isa_v3 / isa_v4), and phomo-ctl runs on emulated CPUs
that lack what this machine has: a log replayed under qemu-user as a Nehalem (x86-64-v2, the
baseline kernels) and as a Haswell (x86-64-v3 kernels, no AVX-512) gives the twists of the
replay on this CPU, bit for bit, for the default and a moment kind (against the Nehalem with
glibc's FMA variants of its maths functions masked here, as a Nehalem has none: NO_FMA_LIBM)."""
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
VENV_BIN = ROOT / ".venv" / "bin"
BASELINE = "x86-64-v2"
TOOLS = ["phomo-ctl", "phomo-camera", "phomo-moments", "phomo-tune", "phomo-bench", "phomo-latency", "phomo-study",
         "phomo-sim"]
# Instructions a baseline CPU (SSE4.2, POPCNT, no AVX) does not have: anything on a ymm, zmm or
# mask register, any VEX/EVEX-encoded instruction (their mnemonics start with v: AVX, AVX2, FMA,
# AVX-512, F16C), and the BMI1/BMI2/LZCNT/MOVBE integer ones of x86-64-v3. (tzcnt is not
# listed: GCC's rep bsf decodes as tzcnt and runs as bsf on older CPUs.)
BEYOND = re.compile(r"%[yz]mm|%k[0-7]\b|^v(?!err|erw)[a-z]|^(andn|bextr|blsi|blsmsk|blsr|bzhi|mulx|pdep|pext|rorx|"
                    r"sarx|shlx|shrx|lzcnt|movbe)\b")
DISPATCHED = re.compile(r"\.arch_x86_64_v[34]\b|isa_v[34]")


def configured_arch():
    cache = (BUILD / "CMakeCache.txt").read_text()
    m = re.search(r"^PHOMO_ARCH:STRING=(.*)$", cache, re.M)
    assert m, "PHOMO_ARCH not in the build's cache"
    return m.group(1)


def beyond_baseline(binary):
    """(function, instruction) pairs beyond the baseline outside the dispatched kernels, and the
    count of such instructions inside them."""
    asm = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary)], capture_output=True, text=True,
                         check=True).stdout
    outside, inside, fn = [], 0, "?"
    for line in asm.splitlines():
        head = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if head:
            fn = head.group(1)
            continue
        parts = line.split("\t")
        if len(parts) < 2 or not BEYOND.search(parts[-1].strip()):
            continue
        if DISPATCHED.search(fn):
            inside += 1
        else:
            outside.append((fn, parts[-1].strip()))
    return outside, inside


@pytest.fixture(scope="module")
def baseline_build():
    arch = configured_arch()
    if arch != BASELINE:
        pytest.skip(f"the build in {BUILD} is for PHOMO_ARCH={arch!r}, not the portable default {BASELINE!r}")
    return BUILD


def test_binaries_hold_nothing_beyond_the_baseline_outside_the_dispatched_kernels(baseline_build):
    for tool in TOOLS:
        outside, inside = beyond_baseline(baseline_build / "bin" / tool)
        assert not outside, f"{tool}: {len(outside)} instructions beyond {BASELINE}, e.g. {outside[:5]}"
        if tool in ("phomo-ctl", "phomo-bench", "phomo-study"):  # they hold the kernels: the clones are there
            assert inside > 1000, f"{tool}: only {inside} AVX instructions in the dispatched kernels"


def test_the_check_sees_a_build_for_a_newer_cpu(tmp_path):
    # the same scan on a function compiled for x86-64-v3 outside any dispatched kernel must flag it
    src = tmp_path / "k.cpp"
    src.write_text("double k(const double* a, int n) { double s = 0; for (int i = 0; i < n; ++i) s += a[i] * a[i];"
                   " return s; }\nint main() { double a[64] = {1}; return (int) k(a, 64); }\n")
    exe = tmp_path / "k"
    subprocess.run(["g++", "-O3", "-march=x86-64-v3", "-ffast-math", str(src), "-o", str(exe)], check=True)
    outside, _ = beyond_baseline(exe)
    assert any(f.startswith("_Z1kPKdi") for f, _ in outside), outside[:5]


SCENE = """camera: {width: 160, height: 120, fovy: 45}
target: {generator: texture, width: 2.0, height: 1.5, pixels: 1024}
poses:
  desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]
  start: [0.03, -0.04, 1.26, 0.03, -0.02, 0.30]
"""
CONFIG = """control:
  zstar: 1.2
timing:
  deadline_ms: 1000.0   # an emulated CPU is slow: no frame is late for this test
"""
CONFIGS = {"homography": CONFIG, "moments": 'method: {kind: "moments", features: "6dof"}\n' + CONFIG}


def write_image_log(path, frames):
    sys.path.insert(0, str(BUILD / "python"))
    import lcm
    from bot_core import image_t, image_metadata_t
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for seq, (img, utime) in enumerate(frames, start=1):
        m = image_t()
        m.utime = utime
        m.height, m.width = img.shape
        m.row_stride = m.width
        m.pixelformat = image_t.PIXEL_FORMAT_GRAY
        m.data = img.astype(np.uint8).tobytes()
        m.size = len(m.data)
        md = image_metadata_t()
        md.key, md.value, md.n = "seq", int(seq).to_bytes(8, "little"), 8
        m.metadata, m.nmetadata = [md], 1
        log.write_event(utime, "PHOMO_IMAGE", m.encode())
    log.close()


@pytest.fixture(scope="module")
def image_log(tmp_path_factory):
    import matplotlib.image as mpimg
    tmp = tmp_path_factory.mktemp("portable")
    (tmp / "scene.yml").write_text(SCENE)
    for kind, text in CONFIGS.items():
        (tmp / f"{kind}.yml").write_text(text)
    d = tmp / "desired"
    d.mkdir()
    sim = BUILD / "bin" / "phomo-sim"
    subprocess.run([sim, "--scene", tmp / "scene.yml", "--snapshot", d / "desired.png", "--at", "desired"], check=True,
                   capture_output=True)
    (d / "desired.png.yml").rename(d / "camera.yml")
    start = np.array([0.03, -0.04, 1.26, 0.03, -0.02, 0.30])
    goal = np.array([0.0, 0.0, 1.2, 0.0, 0.0, 0.1745])
    frames = []
    for i, a in enumerate(np.linspace(0.0, 1.0, 8)):  # from the start towards the goal: twists of every size
        pose = ",".join(f"{v:.6f}" for v in (1 - a) * start + a * goal)
        png = tmp / f"f{i}.png"
        subprocess.run([sim, "--scene", tmp / "scene.yml", "--snapshot", png, f"--pose={pose}"], check=True,
                       capture_output=True)
        frames.append(((mpimg.imread(png) * 255).round().astype(np.uint8), 1_000_000 + 40_000 * i))
    write_image_log(tmp / "images.lcmlog", frames)
    return tmp


# glibc's libm picks its own FMA variants of sin, cos, atan2 and pow on a CPU with FMA: they
# may round the last bit differently from the SSE2 ones a Nehalem gets (measured: the moment
# kind's twists 1e-14 apart, identical once the variants are masked). The comparison with an
# emulated CPU without FMA masks them here too, so that it judges phomo's own code.
NO_FMA_LIBM = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4"


def replay(tmp, kind, out, prefix=(), libm_without_fma=False):
    env = dict(os.environ, GLIBC_TUNABLES=NO_FMA_LIBM) if libm_without_fma else None
    r = subprocess.run([*prefix, BUILD / "bin" / "phomo-ctl", "--config", tmp / f"{kind}.yml", "--desired", tmp / "desired",
                        "--replay", tmp / "images.lcmlog", "--out", tmp / out], capture_output=True, text=True,
                       timeout=900, env=env)
    assert r.returncode == 0, f"{prefix}: rc {r.returncode}\n{r.stderr}"
    assert json.loads(r.stdout)["images"] == 8
    return tmp / out


def twists(log):
    sys.path.insert(0, str(BUILD / "python"))
    import lcm
    from phomo import twist_t
    out = []
    for e in lcm.EventLog(str(log), "r"):
        if e.channel == "PHOMO_TWIST":
            t = twist_t.decode(e.data)
            out.append((t.image_utime, t.status, tuple(t.linear), tuple(t.angular)))
    return out


@pytest.mark.parametrize("kind", ["homography", "moments"])
@pytest.mark.parametrize("cpu", ["Nehalem", "Haswell"])
def test_phomo_ctl_replays_bit_for_bit_on_an_emulated_older_cpu(baseline_build, image_log, cpu, kind):
    qemu = shutil.which("qemu-x86_64")
    assert qemu, "qemu-x86_64 missing: make setup installs qemu-user"
    fma = cpu != "Nehalem"
    here_log = replay(image_log, kind, f"here-{kind}-{cpu}.lcmlog", libm_without_fma=not fma)
    here = twists(here_log)
    assert len(here) == 8 and any(max(map(abs, t[2])) > 1e-4 for t in here), here  # it moved: not all zero
    there_log = replay(image_log, kind, f"{cpu}-{kind}.lcmlog", prefix=(qemu, "-cpu", cpu))
    there = twists(there_log)
    assert there == here, f"{cpu}: {[(a, b) for a, b in zip(here, there) if a != b][:2]}"
    r = subprocess.run([VENV_BIN / "phomo-log", "compare", here_log, there_log, "--json"], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["identical"], r.stdout


@pytest.mark.parametrize("cpu", ["Nehalem", "Haswell"])
def test_phomo_ctl_on_an_emulated_older_cpu_serves_the_simulated_plant_to_the_goal(baseline_build, image_log, cpu,
                                                                                  tmp_path):
    """Live, not replayed: phomo-ctl (the default, homography) under qemu-user as an older CPU,
    phomo-sim natively, in lockstep in a private network namespace, until CONVERGED. The search
    for the taught image runs on the controller's worker (emulated, seconds): the frames
    meanwhile are answered at once with a zero twist, so the lockstep plant goes through many
    frames before it moves; then the controller brings it to the goal."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
    from netns import finish, private_network, wait_for_stderr
    qemu = shutil.which("qemu-x86_64")
    assert qemu, "qemu-x86_64 missing: make setup installs qemu-user"
    url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
    with private_network() as prefix:
        ctl = subprocess.Popen([*prefix, qemu, "-cpu", cpu, BUILD / "bin" / "phomo-ctl", "--config",
                                image_log / "homography.yml", "--desired", image_log / "desired", "--lcm-url", url],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_stderr(ctl, "listening on")
            sim = subprocess.run([*prefix, BUILD / "bin" / "phomo-sim", "--scene", image_log / "scene.yml", "--lockstep",
                                  "--frames", "20000", "--stop-on-converged", "--lcm-url", url],
                                 capture_output=True, text=True, timeout=1200)
        finally:
            ctl.terminate()
            _, err = finish(ctl, timeout=60)
    assert sim.returncode == 0, sim.stderr
    out = json.loads(sim.stdout)
    print(cpu, {k: out[k] for k in ("frames", "converged", "final_translation_error_m", "final_rotation_error_deg")})
    assert out["converged"], out
    assert out["final_translation_error_m"] < 1e-3 and out["final_rotation_error_deg"] < 0.1, out
    assert "per-frame path allocations 0" in err, err
