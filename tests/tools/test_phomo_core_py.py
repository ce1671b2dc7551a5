"""The core from Python (phomo_core, pybind11): the same moments, interaction matrices and
features as phomo-moments' JSON (to 1e-12 relative), images read in place (a strided view and a
uint16 image give the same numbers), the alignment against an image shifted by a known number
of pixels, the servo step of the controller's default, and clear errors on bad input."""
import json
import subprocess

import numpy as np
import pytest

from test_phomo_moments import TOOL, make_scene, numpy_moments, write_pgm

import phomo_core as pc  # noqa: E402  (make build builds it; never skipped: a missing module is a failure)


@pytest.fixture
def scene(tmp_path):
    """phomo-moments' own scene (a 64 x 48 camera, an 8-bit pattern as a PGM), and its Camera."""
    d, cam, img = make_scene(tmp_path)
    return d, cam, img, pc.Camera(cam["w"], cam["h"], cam["fx"], cam["fy"], cam["cx"], cam["cy"])


def tool(*args):
    res = subprocess.run([str(TOOL), *map(str, args), "--json"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def close(a, b, rel=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.all(np.abs(a - b) <= rel * np.maximum(np.abs(b), np.abs(b).max()))


def test_moments_equal_the_tool_and_the_definition(scene):
    d, cam, img, camera = scene
    for weight, extra in (("none", []), ("quartic", ["--border", "0.01"]), ("gauss", ["--a", "3.5"])):
        ref = tool(d / "img.pgm", "--camera", d / "cam.yml", "--order", 6, "--weight", weight, *extra)
        kw = {"border": 0.01} if weight == "quartic" else {"a": 3.5} if weight == "gauss" else {}
        m = pc.moments(img, camera, weight=weight, order=6, **kw)
        names = [f"m{p}{q}" for s in range(7) for q in range(s + 1) for p in [s - q]]
        assert [pc.moment_index(int(n[1]), int(n[2])) for n in names] == list(range(len(names)))
        assert close(m, [ref["moments"][n] for n in names]), weight
    # and the definition, summed in numpy (plain moments)
    ours = pc.moments(img, camera, order=3)
    direct = numpy_moments(img, cam, 3)
    for n, v in direct.items():
        assert abs(ours[pc.moment_index(int(n[1]), int(n[2]))] - v) <= 1e-12 * max(1.0, abs(v)), n


def test_import_phomo_gives_the_core_beside_the_message_types(scene):
    """`import phomo` (the LCM types' package, which the build extends): the same moments as
    phomo-moments to 1e-12, the message types as before, and a clear error for a name in neither."""
    import phomo

    d, cam, img, _ = scene
    camera = phomo.Camera(cam["w"], cam["h"], cam["fx"], cam["fy"], cam["cx"], cam["cy"])
    ref = tool(d / "img.pgm", "--camera", d / "cam.yml", "--order", 4, "--weight", "none")
    names = [f"m{p}{q}" for s in range(5) for q in range(s + 1) for p in [s - q]]
    assert close(phomo.moments(img, camera, order=4), [ref["moments"][n] for n in names])
    assert phomo.Servo is pc.Servo and "Aligner" in dir(phomo)
    msg = phomo.twist_t()
    assert phomo.twist_t.decode(msg.encode()).frame_id == msg.frame_id
    with pytest.raises(AttributeError, match="neither a message type nor in phomo_core"):
        phomo.no_such_thing


def test_images_are_read_in_place_whatever_their_layout(scene):
    _, _, img, camera = scene
    m = pc.moments(img, camera)
    wide = np.zeros((img.shape[0], img.shape[1] + 7), np.uint8)
    wide[:, 3:3 + img.shape[1]] = img
    assert np.array_equal(pc.moments(wide[:, 3:3 + img.shape[1]], camera), m)  # a strided view, not a copy
    assert close(pc.moments((img.astype(np.uint16) * 257), camera), m)      # 16 bits: the same intensities
    assert close(pc.moments(img.astype(np.float32) / 255, camera), m, 1e-6)
    for bad, said in ((img[:, ::2], "contiguous"), (img.astype(np.int32), "dtype"), (img[None], "2-D"),
                      (img[:40], "but the camera is")):
        with pytest.raises(ValueError, match=said):
            pc.moments(bad, camera)
    with pytest.raises(ValueError, match="weight must be"):
        pc.moments(img, camera, weight="cubic")


def test_interaction_and_features_equal_the_tool(scene):
    d, _, img, camera = scene
    ref = tool(d / "img.pgm", "--camera", d / "cam.yml", "--order", 5, "--interaction", "--plane", "0.1,-0.2,0.9")
    L = pc.moment_interaction(img, camera, order=5, plane=(0.1, -0.2, 0.9))
    names = [f"m{s - q}{q}" for s in range(5) for q in range(s + 1)]
    assert L.shape == (len(ref["L_moments"]), 6) == (len(names), 6)
    assert close(L, [ref["L_moments"][n] for n in names])
    for fset, w in (("6dof", ["--weight", "quartic", "--border", "0.01"]), ("4dof", [])):
        shifted = np.roll(img, 2, axis=1)
        write_pgm(d / "cur.pgm", shifted)
        ref = tool(d / "cur.pgm", "--camera", d / "cam.yml", "--features", fset, "--desired", d / "img.pgm",
                   "--depth", 1.3, *w)
        kw = {"weight": "quartic", "border": 0.01} if w else {}
        f = pc.features(shifted, camera, set=fset, desired=img, plane=(0, 0, 1 / 1.3), **kw)
        assert f["names"] == ref["features"]["names"], fset
        assert close(f["values"], ref["features"]["values"]), fset
        assert close(f["L"], ref["L"]), fset
        assert f["a_star"] == pytest.approx(ref["features"]["a_star"], rel=1e-12)


def test_alignment_and_servo_step(tmp_path):
    """The default's alignment of a texture shifted by 3 pixels: G's translation 3 / fx, the
    residual small, then the servo step of the embedded default moves the camera the right way."""
    cam = pc.Camera.from_fovy(160, 120, 45)
    # a texture with no period (smoothed noise, fixed seed): one place fits
    noise = np.random.default_rng(7).normal(size=(120, 200))
    k = np.exp(-0.5 * (np.arange(-8, 9) / 3.0) ** 2)
    tex = np.apply_along_axis(lambda r: np.convolve(r, k, "same"), 1, noise)
    tex = np.apply_along_axis(lambda c: np.convolve(c, k, "same"), 0, tex)
    tex = 128 + 90 * tex / tex.std()
    desired = np.ascontiguousarray(tex[:, 20:180]).clip(0, 255).astype(np.uint8)
    current = np.ascontiguousarray(tex[:, 23:183]).clip(0, 255).astype(np.uint8)  # the view 3 px to the right
    al = pc.Aligner(cam, desired, 1.2)
    r = al.align(current)
    assert r["ok"] and r["acquired"] and r["residual"] < 3.0, r
    # the taught pixel x maps to G x: content 3 pixels right in the taught image is at x here
    assert r["G"][0, 2] == pytest.approx(-3.0 / cam.fx, abs=0.05 / cam.fx)
    assert abs(r["G"][1, 2]) < 0.05 / cam.fy
    r2 = al.align(current)
    assert r2["ok"] and not r2["acquired"]  # tracked from the first
    assert not al.self_match()["ambiguous"]  # smoothed noise: no other place fits
    tiled = np.ascontiguousarray(np.tile(desired[:40, :40], (3, 4)))  # a 40-pixel tile, repeated
    sm = pc.Aligner(cam, tiled, 1.2).self_match()
    assert sm["ok"] and sm["ambiguous"], sm
    shift = np.array([sm["G"][0, 2] * cam.fx, sm["G"][1, 2] * cam.fy])  # where the taught centre goes
    assert np.abs(shift - 40 * np.round(shift / 40)).max() < 1.0 and np.abs(shift).max() > 20, shift
    servo = pc.Servo(cam, desired)
    assert servo.method == "homography"
    step = servo.step(current, dt=0.04)
    assert step["status"] == "ok", step
    # the camera is 3 px (3 / fx * 1.2 m) to the right of the goal: it must move left (-x)
    assert step["twist"][0] < 0 and abs(step["twist"][1]) < 0.2 * abs(step["twist"][0]), step["twist"]
    with pytest.raises(Exception, match="homography.acquisition_range"):
        (tmp_path / "bad.yml").write_text("homography:\n  acquisition_range: 3\n")
        pc.Servo(cam, desired, str(tmp_path / "bad.yml"))
