"""The picture of the servo: what the camera sees, the taught image, their difference, the
error and the twist over time (phomo-monitor --picture, live or from a log).

The difference is taken after the alignment the controller estimated, for the default
(kind homography): the taught image warped into the current view by the homography of the
plane rebuilt from the status's pose (t / Z*, theta-u of the current camera in the taught
frame), so that what is left is what the alignment does not explain (an occluder, a change
of light, an error of the estimate). For the moment kinds, and for the 4-DOF default, whose
status does not carry the whole pose, the plain difference.
"""
import os
import re
from collections import deque
from pathlib import Path

import numpy as np

from . import types

HISTORY = 600  # frames of error and twist kept for the plots


def read_camera(path):
    """fx, fy, cx, cy, width, height from a taught directory's camera.yml (OpenCV's YAML)."""
    text = Path(path).read_text()
    w = int(re.search(r"image_width:\s*(\d+)", text).group(1))
    h = int(re.search(r"image_height:\s*(\d+)", text).group(1))
    block = re.search(r"camera_matrix:.*?data:\s*\[([^\]]*)\]", text, re.S).group(1)
    k = [float(x) for x in block.replace("\n", " ").split(",")]
    return k[0], k[4], k[2], k[5], w, h


def read_gray(path):
    """An 8-bit gray image (PNG or PGM) as float 0-255."""
    import matplotlib.image as mpimg
    a = mpimg.imread(str(path))
    if a.ndim == 3:
        a = a[..., :3].mean(axis=2)
    if a.dtype != np.uint8 and a.max() <= 1.0:
        a = a * 255.0
    return a.astype(np.float64)


def rotation(tu):
    """The rotation of a theta-u vector (Rodrigues)."""
    tu = np.asarray(tu, dtype=float)
    th = np.linalg.norm(tu)
    if th < 1e-12:
        return np.eye(3)
    u = tu / th
    ux = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(th) * ux + (1 - np.cos(th)) * ux @ ux


def homography_from_status(features):
    """G (normalized coordinates, taught -> current) from the default's features: s = (c*t_c / Z*,
    theta-u of c*R_c). cMc* = (c*Mc)^-1, G = R + t e3^T / Z* with R = c*R_c^T and
    t / Z* = -R s[:3]: Z* cancels."""
    s = np.asarray(features[:6], dtype=float)
    R = rotation(s[3:6]).T
    G = R.copy()
    G[:, 2] += -R @ s[:3]
    return G


def warp_into(taught, H, shape):
    """The taught image seen through the pixel homography H (taught -> current): for each
    current pixel the taught one H^-1 maps it to, bilinear; NaN outside the taught image."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(float)
    P = np.linalg.solve(H, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = P[0] / P[2], P[1] / P[2]
    th, tw = taught.shape
    ok = (P[2] > 0) & (x >= 0) & (x <= tw - 1) & (y >= 0) & (y <= th - 1)
    x0 = np.clip(np.floor(np.where(ok, x, 0)).astype(int), 0, tw - 2)
    y0 = np.clip(np.floor(np.where(ok, y, 0)).astype(int), 0, th - 2)
    fx, fy = np.where(ok, x, 0) - x0, np.where(ok, y, 0) - y0
    t = taught
    val = ((1 - fy) * ((1 - fx) * t[y0, x0] + fx * t[y0, x0 + 1]) + fy * ((1 - fx) * t[y0 + 1, x0] + fx * t[y0 + 1, x0 + 1]))
    return np.where(ok, val, np.nan).reshape(h, w)


class Picture:
    """Keeps the newest image, the statuses' errors and the twists, and draws them."""

    def __init__(self, desired_dir):
        d = Path(desired_dir)
        png = d / "desired.png"
        if not png.exists():
            raise FileNotFoundError(f"{d}: no desired.png (a directory written by phomo-ctl --teach)")
        self.taught = read_gray(png)
        self.camera = read_camera(d / "camera.yml") if (d / "camera.yml").exists() else None
        self.image = None          # the newest frame (float 0-255)
        self.image_utime = 0
        self.status = None
        self.errors = deque(maxlen=HISTORY)   # (iteration, error[6])
        self.twists = deque(maxlen=HISTORY)   # (index, v[3] + w[3])
        self.labels = None
        self.dof = None
        self.drawn = 0

    def on_image(self, m):
        from .log_cli import image_array
        try:
            a = image_array(m)
        except Exception:
            return
        if a is None:
            return
        self.image = a.astype(np.float64) * (255.0 / 65535.0 if a.dtype == np.uint16 else 1.0)
        self.image_utime = m.utime

    def on_status(self, m, dof=None):
        self.status = m
        self.dof = dof
        n = m.nfeatures
        self.labels = types.error_labels(m.method, n, dof)
        if m.image_utime != 0 and m.mode != types.status_t.MODE_ACQUIRING:
            self.errors.append((int(m.iteration), list(m.error[:n])))

    def on_twist(self, m):
        self.twists.append((len(self.twists) and self.twists[-1][0] + 1, list(m.linear) + list(m.angular)))

    def aligned(self):
        """The taught image in the current view (the alignment's, when the status has it) and
        whether it was aligned."""
        s = self.status
        if (self.camera is not None and s is not None and s.method == "homography" and s.nfeatures == 6
                and self.dof != 4 and s.mode in (types.status_t.MODE_HOMOGRAPHY, types.status_t.MODE_CONVERGED)
                and np.all(np.isfinite(s.features[:6]))):
            fx, fy, cx, cy, _, _ = self.camera
            K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
            H = K @ homography_from_status(s.features) @ np.linalg.inv(K)
            return warp_into(self.taught, H, self.image.shape), True
        if self.taught.shape == self.image.shape:
            return self.taught, False
        return None, False

    def difference(self):
        """current - taught (after the alignment when there is one), its mean |.| over the pixels
        both see, and whether aligned."""
        if self.image is None:
            return None, float("nan"), False
        ref, aligned = self.aligned()
        if ref is None:
            return None, float("nan"), False
        diff = self.image - ref
        both = np.isfinite(diff)
        return diff, float(np.mean(np.abs(diff[both]))) if both.any() else float("nan"), aligned

    def draw(self, path):
        """The figure, written aside and renamed into place (a reader never sees half a PNG)."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig = plt.figure(figsize=(13, 7.5), dpi=80)
        gs = fig.add_gridspec(2, 3, height_ratios=[1.1, 1])
        s = self.status
        mode = types.MODES.get(s.mode, str(s.mode)) if s is not None else "no status yet"
        fault = types.FAULTS.get(s.fault, str(s.fault)) if s is not None and s.fault else "-"
        fig.suptitle(f"phomo: {mode}   frame {int(s.iteration) if s is not None else '-'}   fault {fault}"
                     + (f"   |e| {s.error_norm:.3g}" if s is not None and np.isfinite(s.error_norm) else ""), fontsize=12)
        ax = fig.add_subplot(gs[0, 0])
        if self.image is not None:
            ax.imshow(self.image, cmap="gray", vmin=0, vmax=255)
        ax.set_title("current image")
        ax = fig.add_subplot(gs[0, 1])
        ax.imshow(self.taught, cmap="gray", vmin=0, vmax=255)
        ax.set_title("taught image")
        ax = fig.add_subplot(gs[0, 2])
        diff, mad, aligned = self.difference()
        if diff is not None:
            # the scale follows the difference (its 99th percentile, at least 8 gray levels): a
            # good alignment's small residue stays visible
            finite = np.abs(diff[np.isfinite(diff)])
            lim = max(8.0, float(np.percentile(finite, 99))) if finite.size else 128.0
            im = ax.imshow(diff, cmap="RdBu_r", vmin=-lim, vmax=lim)
            fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02)
        ax.set_title(("current - taught, aligned" if aligned else "current - taught (not aligned)")
                     + (f"\nmean |.| {mad:.1f} gray levels" if np.isfinite(mad) else ""), fontsize=10)
        for a in fig.axes[:3]:
            a.set_xticks([])
            a.set_yticks([])
        ax = fig.add_subplot(gs[1, 0:2])
        if self.errors:
            it = [e[0] for e in self.errors]
            E = np.array([e[1] for e in self.errors])
            for k in range(E.shape[1]):
                ax.plot(it, E[:, k], label=(self.labels or [str(i) for i in range(E.shape[1])])[k])
            ax.legend(loc="upper right", fontsize=8, ncol=E.shape[1])
        ax.set_title(types.error_title(s.method if s is not None else "")[0], fontsize=10)
        ax.set_xlabel("frame")
        ax.grid(alpha=0.3)
        ax = fig.add_subplot(gs[1, 2])
        if self.twists:
            T = np.array([t[1] for t in self.twists])
            k = np.arange(len(T))
            for j, name in enumerate(["vx", "vy", "vz"]):
                ax.plot(k, T[:, j], label=name + " m/s")
            for j, name in enumerate(["wx", "wy", "wz"]):
                ax.plot(k, T[:, 3 + j], "--", label=name + " rad/s")
            ax.legend(loc="upper right", fontsize=7, ncol=2)
        ax.set_title("twists sent (zero while searching or holding)", fontsize=10)
        ax.set_xlabel("twist, in order")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(path.name + ".part.png")
        fig.savefig(part)
        plt.close(fig)
        os.replace(part, path)
        self.drawn += 1
        plain = float("nan")
        if self.image is not None and self.taught.shape == self.image.shape:
            plain = float(np.mean(np.abs(self.image - self.taught)))
        return {"path": str(path), "mode": mode, "aligned": aligned, "difference_mean_abs": mad,
                "plain_difference_mean_abs": plain, "frame": int(s.iteration) if s is not None else None}
