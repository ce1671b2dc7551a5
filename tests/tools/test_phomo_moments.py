"""phomo-moments from the outside: its JSON against an independent numpy computation of
the definition (MATH.md sections 1-3), and its one-line errors on bad input."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

BUILD = Path(os.environ.get("PHOMO_BUILD", Path(__file__).resolve().parents[2] / "build"))
TOOL = BUILD / "bin" / "phomo-moments"

CAMERA_YAML = """%YAML:1.0
---
image_width: {w}
image_height: {h}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {fx}, 0., {cx}, 0., {fy}, {cy}, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
"""


def write_pgm(path, img):
    """8-bit (uint8) or 16-bit (uint16, big-endian as the format says) binary PGM."""
    maxval = 255 if img.dtype == np.uint8 else 65535
    data = img.astype(">u2").tobytes() if maxval == 65535 else img.tobytes()
    path.write_bytes(b"P5\n%d %d\n%d\n" % (img.shape[1], img.shape[0], maxval) + data)


def make_scene(tmp_path):
    """A 64 x 48 camera file and an 8-bit pattern written as a PGM into tmp_path."""
    h, w = 48, 64
    cam = dict(w=w, h=h, fx=70.0, fy=66.0, cx=30.2, cy=25.7)
    (tmp_path / "cam.yml").write_text(CAMERA_YAML.format(**cam))
    v, u = np.mgrid[0:h, 0:w]
    img = (120 + 90 * np.sin(0.21 * u + 0.4) * np.cos(0.17 * v) + 0.5 * u).clip(0, 255).astype(np.uint8)
    write_pgm(tmp_path / "img.pgm", img)
    return tmp_path, cam, img


@pytest.fixture
def scene(tmp_path):
    return make_scene(tmp_path)


def run(*args, check=True):
    res = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True)
    if check:
        assert res.returncode == 0, res.stderr
    return res


def numpy_moments(img, cam, order, weight=None, a=0.0, K=1.0, maxval=255.0):
    h, w = img.shape
    v, u = np.mgrid[0:h, 0:w].astype(float)
    x = (u - cam["cx"]) / cam["fx"]
    y = (v - cam["cy"]) / cam["fy"]
    r2 = x * x + y * y
    wt = {None: 1.0, "gauss": K * np.exp(-a * r2), "quartic": K * np.exp(-a * r2 * r2)}[weight]
    f = wt * img.astype(float) / maxval / (cam["fx"] * cam["fy"])
    out = {}
    for k in range(order + 1):
        for q in range(k + 1):
            p = k - q
            out[f"m{p}{q}"] = float(np.sum(x**p * y**q * f))
    return out


@pytest.mark.parametrize("weight", [None, "gauss", "quartic"])
def test_moments_match_numpy(scene, weight):
    d, cam, img = scene
    args = [d / "img.pgm", "--camera", d / "cam.yml", "--order", 5, "--json"]
    if weight:
        args += ["--weight", weight]
    out = json.loads(run(*args).stdout)
    a = out["weight"]["a"]
    if weight:
        assert a > 0
    ref = numpy_moments(img, cam, 5, weight, a)
    assert list(out["moments"].keys()) == list(ref.keys())  # order: m00 m10 m01 m20 m11 m02 ...
    scale = max(abs(v) for v in ref.values())
    for k, v in ref.items():
        assert out["moments"][k] == pytest.approx(v, rel=1e-10, abs=1e-13 * scale), k


def test_sixteen_bit_image(scene):
    d, cam, img = scene
    img16 = img.astype(np.uint16) * 257 + 3
    write_pgm(d / "img16.pgm", img16)
    out = json.loads(run(d / "img16.pgm", "--camera", d / "cam.yml", "--order", 2, "--json").stdout)
    ref = numpy_moments(img16, cam, 2, maxval=65535.0)
    for k, v in ref.items():
        assert out["moments"][k] == pytest.approx(v, rel=1e-10, abs=1e-15), k


def test_interaction_of_plain_moments_on_a_parallel_plane(scene):
    """Closed form for A = B = 0, C = 1/Z (MATH.md section 3), from the printed moments."""
    d, cam, img = scene
    z = 1.7
    out = json.loads(run(d / "img.pgm", "--camera", d / "cam.yml", "--order", 3,
                         "--depth", z, "--interaction", "--json").stdout)
    m = out["moments"]
    L = out["L_moments"]
    assert set(L) == {"m00", "m10", "m01", "m20", "m11", "m02"}  # order 3 - 1
    C = 1 / z
    np.testing.assert_allclose(L["m00"], [0, 0, 2 * C * m["m00"], 3 * m["m01"], -3 * m["m10"], 0],
                               rtol=1e-12, atol=1e-15)
    # m10: vx = -C m00, vz = 3 C m10, wx = 4 m11, wy = -m00 - 4 m20, wz = m01
    np.testing.assert_allclose(L["m10"], [-C * m["m00"], 0, 3 * C * m["m10"], 4 * m["m11"],
                                          -m["m00"] - 4 * m["m20"], m["m01"]], rtol=1e-12, atol=1e-15)


def test_quartic_interaction_needs_five_more_orders(scene):
    d, _, _ = scene
    out = json.loads(run(d / "img.pgm", "--camera", d / "cam.yml", "--weight", "quartic",
                         "--order", 8, "--plane", "0.1,-0.05,0.6", "--interaction", "--json").stdout)
    assert len(out["moments"]) == 45
    assert list(out["L_moments"]) == ["m00", "m10", "m01", "m20", "m11", "m02",
                                      "m30", "m21", "m12", "m03"]
    assert out["plane"] == [0.1, -0.05, 0.6]


@pytest.mark.parametrize("args, needle", [
    (["MISSING.png", "--camera", "{d}/cam.yml"], "cannot read image"),
    (["{d}/img.pgm", "--camera", "{d}/nope.yml"], "cannot read camera file"),
    (["{d}/img.pgm"], "missing --camera"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--weight", "gaussian"], "--weight must be"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--order", "x"], "not an integer"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--order", "13"], "--order must be"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--depth", "-1"], "--depth must be positive"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--plane", "1,2"], "3 comma-separated"),
    (["{d}/img.pgm", "--camera", "{d}/cam.yml", "--bogus"], "unknown option --bogus"),
    (["{d}/small.pgm", "--camera", "{d}/cam.yml"], "image is 10x8 but"),
    (["{d}/junk.png", "--camera", "{d}/cam.yml"], "cannot read image"),
])
def test_bad_input_one_line_error(scene, args, needle):
    d, _, _ = scene
    write_pgm(d / "small.pgm", np.zeros((8, 10), np.uint8))
    (d / "junk.png").write_bytes(b"not a png at all")
    res = run(*[a.format(d=d) for a in args], check=False)
    assert res.returncode != 0
    assert res.stdout == ""
    first = res.stderr.splitlines()[0]
    assert first.startswith("phomo-moments: ") and needle in first, res.stderr


def test_roi_matches_numpy_on_the_window(scene):
    d, cam, img = scene
    out = json.loads(run(d / "img.pgm", "--camera", d / "cam.yml", "--order", 3,
                         "--roi", "5,7,41,30", "--json").stdout)
    assert out["roi"] == [5, 7, 41, 30]
    masked = np.zeros_like(img)
    masked[7:30, 5:41] = img[7:30, 5:41]
    ref = numpy_moments(masked, cam, 3)
    for k, v in ref.items():
        assert out["moments"][k] == pytest.approx(v, rel=1e-10, abs=1e-15), k
    bad = run(d / "img.pgm", "--camera", d / "cam.yml", "--roi", "0,0,65,48", check=False)
    assert bad.returncode != 0 and "region of interest" in bad.stderr


def numpy_features(m, a_star, z_star, d1, d2, rs=3):
    """The features of MATH.md sections 4-5 from raw moments, written independently."""
    from math import comb, atan2, sqrt, cos, sin
    xg, yg = m["m10"] / m["m00"], m["m01"] / m["m00"]
    mu = {}
    for p in range(4):
        for q in range(4 - p):
            mu[p, q] = sum(comb(p, k) * comb(q, l) * (-xg) ** (p - k) * (-yg) ** (q - l) * m[f"m{k}{l}"]
                           for k in range(p + 1) for l in range(q + 1))
    alpha = 0.5 * atan2(2 * mu[1, 1], mu[2, 0] - mu[0, 2])
    an = z_star * sqrt(a_star / m["m00"])

    def ratio(delta):
        xs, ys = sqrt(m["m00"]) * cos(alpha + delta), sqrt(m["m00"]) * sin(alpha + delta)
        t = {(p, q): sum(comb(p, k) * comb(q, l) * xs ** k * ys ** l * mu[p - k, q - l]
                         for k in range(p + 1) for l in range(q + 1))
             for p in range(4) for q in range(4 - p)}
        i1 = t[2, 0] * t[0, 2] - t[1, 1] ** 2
        i2 = -t[3, 0] * t[1, 2] + t[2, 1] ** 2 - t[0, 3] * t[2, 1] + t[1, 2] ** 2
        i3 = 3 * t[3, 0] * t[1, 2] + t[3, 0] ** 2 + 3 * t[0, 3] * t[2, 1] + t[0, 3] ** 2
        return {1: i2 / i1 ** 1.25, 2: i3 / i1 ** 1.25, 3: i3 / i2}[rs]

    return [xg * an, yg * an, an, ratio(d1), ratio(d2), alpha]


@pytest.mark.parametrize("rs", [1, 2, 3])
def test_features_match_numpy(scene, rs):
    d, cam, img = scene
    write_pgm(d / "desired.pgm", np.roll(img, 2, axis=1))
    out = json.loads(run(d / "img.pgm", "--camera", d / "cam.yml", "--features", "6dof", "--rs", rs,
                         "--shift", "20,110", "--desired", d / "desired.pgm", "--zstar", 1.5,
                         "--json").stdout)
    f = out["features"]
    assert f["names"] == ["xn", "yn", "an", f"rs{rs}_p1", f"rs{rs}_p2", "alpha"]
    desired = numpy_moments(np.roll(img, 2, axis=1), cam, 3)
    ref = numpy_features(numpy_moments(img, cam, 3), desired["m00"], 1.5, np.radians(20), np.radians(110), rs)
    np.testing.assert_allclose(f["values"], ref, rtol=1e-9)
    assert len(out["L"]) == 6 and all(len(r) == 6 for r in out["L"])


def test_four_dof_features_and_parallel_plane_rows(scene):
    d, cam, img = scene
    out = json.loads(run(d / "img.pgm", "--camera", d / "cam.yml", "--features", "4dof", "--depth", 2.0,
                         "--json").stdout)
    f = out["features"]
    assert f["names"] == ["xn", "yn", "an", "alpha"]
    assert f["z_star"] == 2.0 and f["values"][2] == pytest.approx(2.0)  # a* from the image itself
    L = np.array(out["L"])
    # plain moments, parallel plane at Z = Z*: L_an = (0, 0, -1, ., ., 0), L_alpha(wz) = -1
    np.testing.assert_allclose(L[2, [0, 1, 2, 5]], [0, 0, -1, 0], atol=1e-9)
    assert L[3, 5] == pytest.approx(-1.0)


def test_alpha_on_the_controllers_branch_with_desired(scene):
    """--desired reports alpha on the branch nearest the desired image's alpha* (as the controller
    does), so a rotation across the principal value's cut (+-90 deg) is continuous; without it,
    the principal value."""
    d, cam, _ = scene
    h, w = 48, 64
    v, u = np.mgrid[0:h, 0:w].astype(float)
    x, y = (u - cam["cx"]) / cam["fx"], (v - cam["cy"]) / cam["fy"]

    def ellipse(deg):  # an elongated bright blob whose axis is at deg in normalized coordinates
        t = np.radians(deg)
        a, b = np.cos(t) * x + np.sin(t) * y, -np.sin(t) * x + np.cos(t) * y
        return (1 + 240 * np.exp(-(a ** 2 / 0.02 + b ** 2 / 0.002))).astype(np.uint8)

    write_pgm(d / "desired.pgm", ellipse(86))
    write_pgm(d / "cur.pgm", ellipse(94))
    ref = numpy_features(numpy_moments(ellipse(94), cam, 3), 1.0, 1.0, 0.0, np.pi / 2)[5]
    star = numpy_features(numpy_moments(ellipse(86), cam, 3), 1.0, 1.0, 0.0, np.pi / 2)[5]
    assert star > 1.0 and ref < -1.0  # principal values on either side of the cut
    on = json.loads(run(d / "cur.pgm", "--camera", d / "cam.yml", "--features", "6dof", "--desired",
                        d / "desired.pgm", "--json").stdout)["features"]
    off = json.loads(run(d / "cur.pgm", "--camera", d / "cam.yml", "--features", "6dof", "--json").stdout)["features"]
    assert off["alpha_ref"] is None
    assert off["values"][5] == pytest.approx(ref, rel=1e-9)
    assert on["alpha_ref"] == pytest.approx(star, rel=1e-9)
    assert on["values"][5] == pytest.approx(ref + np.pi, rel=1e-9)  # +94 deg, the desired's side of the cut
