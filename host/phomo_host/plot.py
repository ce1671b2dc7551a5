"""phomo-plot: the figures a person reads after a run, as PNG files and an index.html."""
import argparse
import html
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import atomic, logio, types  # noqa: E402
from .log_cli import image_array  # noqa: E402


def rotation(tu):
    th = np.linalg.norm(tu)
    if th < 1e-12:
        return np.eye(3)
    k = np.asarray(tu) / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def camera_positions(poses):
    """Camera centres in the target frame: -R^T t of each cMo."""
    return np.array([-rotation(p.cMo_tu).T @ np.asarray(p.cMo_t) for p in poses])


def geodesic_area(path):
    """Area between the camera's path and the straight line from its start to its end
    (the metric of Gans et al. 2003, thesis Table 3.2): the sum over path segments of the
    triangle each makes with the line's closest points, in m^2."""
    a, b = path[0], path[-1]
    d = b - a
    L = np.linalg.norm(d)
    if L < 1e-12 or len(path) < 2:
        return 0.0
    u = d / L
    proj = a + np.outer(np.clip((path - a) @ u, 0, L), u)
    area = 0.0
    for i in range(len(path) - 1):
        # quadrilateral path[i], path[i+1], proj[i+1], proj[i] as two triangles
        p0, p1, q1, q0 = path[i], path[i + 1], proj[i + 1], proj[i]
        area += 0.5 * np.linalg.norm(np.cross(p1 - p0, q1 - p0)) + 0.5 * np.linalg.norm(np.cross(q1 - p0, q0 - p0))
    return float(area)


def decoded(log, channel):
    out = []
    for e in log.channel(channel):
        m = types.decode(e.data)
        if m is not None:
            out.append(m)
    return out


def make(log, out):
    out.mkdir(parents=True, exist_ok=True)
    figs = []

    def save(fig, name, caption):
        fig.tight_layout()
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        figs.append((name, caption))

    st = [s for s in decoded(log, "PHOMO_STATUS") if s.image_utime != 0]
    tw = [t for t in decoded(log, "PHOMO_TWIST") if t.image_utime != 0]
    po = decoded(log, "PHOMO_POSE")
    im = decoded(log, "PHOMO_IMAGE")
    summary = {"frames": len(st)}
    if st:
        it = np.array([s.iteration for s in st])
        n = st[0].nfeatures
        err = np.array([s.error[:n] for s in st])
        names = {4: ["xn", "yn", "an", "alpha"], 6: ["xn", "yn", "an", "rs_p1", "rs_p2", "alpha"]}.get(n, [str(i) for i in range(n)])
        fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
        for i in range(n):
            ax[0].plot(it, err[:, i], label=names[i])
            ax[1].semilogy(it, np.abs(err[:, i]) + 1e-16, label=names[i])
        ax[0].set(title="Feature errors s - s*", xlabel="iteration", ylabel="error (feature units; alpha in rad)")
        ax[1].set(title="Feature errors, log scale", xlabel="iteration", ylabel="|s - s*|")
        ax[0].legend(fontsize=8)
        ax[1].legend(fontsize=8)
        for a in ax:
            a.grid(alpha=0.3)
        save(fig, "errors.png", "Feature errors against the iteration, linear and log scale.")

        lat = np.array([s.total_us for s in st]) / 1e3
        dl = st[0].deadline_us / 1e3
        miss = lat > dl
        fig, ax = plt.subplots(figsize=(12, 3.8))
        ax.plot(it, lat, lw=0.8, label="image arrival to twist published")
        ax.axhline(dl, color="r", ls="--", label=f"deadline {dl:g} ms")
        if miss.any():
            ax.plot(it[miss], lat[miss], "rx", label=f"misses ({miss.sum()})")
        ax.set(title="Per-frame latency in the controller", xlabel="iteration", ylabel="ms", yscale="log")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        save(fig, "latency.png", "Controller latency per frame (monotonic clock), with the deadline and the misses.")
        summary.update({"latency_ms_p50": float(np.median(lat)), "latency_ms_p99": float(np.percentile(lat, 99)),
                        "deadline_misses": int(miss.sum())})

        fig, ax = plt.subplots(2, 1, figsize=(12, 5.5), sharex=True)
        ax[0].semilogy(it, [max(s.condition, 1e-16) for s in st])
        ax[0].set(title="Condition number of the solved matrix", ylabel="cond")
        modes = np.array([s.mode for s in st])
        ax[1].step(it, modes, where="post")
        ax[1].set_yticks(sorted(types.MODES), [types.MODES[k] for k in sorted(types.MODES)])
        ax[1].set(title="Controller mode", xlabel="iteration")
        for a in ax:
            a.grid(alpha=0.3)
        save(fig, "condition_modes.png", "Condition number of Lhat (or of the luminance H) and the mode switches.")
    if tw:
        t = np.array([x.utime for x in tw], float)
        t = (t - t[0]) / 1e6
        lin = np.array([x.linear for x in tw])
        ang = np.array([x.angular for x in tw])
        fig, ax = plt.subplots(1, 2, figsize=(12, 4))
        for i, c in enumerate("xyz"):
            ax[0].plot(t, lin[:, i], label=f"v{c}")
            ax[1].plot(t, ang[:, i], label=f"w{c}")
        ax[0].set(title="Commanded linear velocity (camera frame)", xlabel="time (s)", ylabel="m/s")
        ax[1].set(title="Commanded angular velocity (camera frame)", xlabel="time (s)", ylabel="rad/s")
        for a in ax:
            a.legend(fontsize=8)
            a.grid(alpha=0.3)
        save(fig, "velocities.png", "The twists the controller published.")
    if len(po) >= 2:
        path = camera_positions(po)
        area = geodesic_area(path)
        des = -rotation(po[-1].desired_cMo_tu).T @ np.asarray(po[-1].desired_cMo_t)
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        ax.plot(*path.T, label="camera path")
        ax.plot(*np.array([path[0], path[-1]]).T, "k--", label="straight line")
        ax.scatter(*path[0], color="g", label="start")
        ax.scatter(*des, color="r", marker="*", s=80, label="desired")
        ax.set(title=f"Camera centre in the target frame\n(area to the straight line {area * 1e4:.1f} cm^2)",
               xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
        ax.legend(fontsize=8)
        save(fig, "path.png", "The camera's path (ground truth) against the straight line, with the geodesic-area metric.")
        summary.update({"path_length_m": float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
                        "geodesic_area_m2": area, "final_position_error_m": float(np.linalg.norm(path[-1] - des))})
    arrays = [a for a in (image_array(m) for m in (im[:1] + im[-1:])) if a is not None]
    if len(arrays) == 2:
        first, last = arrays[0].astype(float), arrays[1].astype(float)
        fig, ax = plt.subplots(1, 3, figsize=(14, 4))
        ax[0].imshow(first, cmap="gray", vmin=0, vmax=255)
        ax[0].set_title("first image")
        ax[1].imshow(last, cmap="gray", vmin=0, vmax=255)
        ax[1].set_title("last image")
        d = ax[2].imshow(last - first, cmap="RdBu", vmin=-255, vmax=255)
        ax[2].set_title("last - first")
        fig.colorbar(d, ax=ax[2], fraction=0.04)
        for a in ax:
            a.axis("off")
        save(fig, "images.png", "The first and last images of the run and their difference (intensity, 0-255).")
    rows = "\n".join(f'<h3>{html.escape(c)}</h3><img src="{n}" style="max-width:100%">' for n, c in figs)
    damage = "".join(f"<p><b>Log damaged at byte {d.offset}: {html.escape(d.error)}</b>; {d.skipped} bytes skipped, "
                     "everything readable around it is shown.</p>" for d in log.damage)
    (out / "index.html").write_text(
        f"<!doctype html><html><head><meta charset='utf-8'><title>phomo run {html.escape(log.path)}</title></head>"
        f"<body><h1>phomo run</h1><p>{html.escape(log.path)}: {len(log.events)} events</p>{damage}"
        f"<pre>{html.escape(json.dumps(summary, indent=2))}</pre>{rows}</body></html>\n")
    return summary, [n for n, _ in figs]


def main(argv=None):
    p = argparse.ArgumentParser(prog="phomo-plot", description="Figures and index.html for a phomo LCM log.",
                                epilog="exit status: 0 done; 1 the log cannot be read or holds no controller frames; "
                                       "2 usage; 3 done, but the log was damaged (skipped and reported). The report is "
                                       "built beside OUT and renamed into place: a killed run leaves OUT as it was.")
    p.add_argument("log")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    try:
        log = logio.read(args.log, progress=True)
    except OSError as e:
        print(f"phomo-plot: {e.filename or args.log}: {e.strerror or e}", file=sys.stderr)
        return 1
    for d in log.damage:
        print(f"phomo-plot: {log.path}: damaged at byte {d.offset} ({d.error}), skipped {d.skipped} bytes", file=sys.stderr)
    if not any(e.channel in ("PHOMO_STATUS", "PHOMO_TWIST", "PHOMO_POSE", "PHOMO_IMAGE") for e in log.events):
        print(f"phomo-plot: {log.path}: no phomo messages in {len(log.events)} readable events: no report written",
              file=sys.stderr)
        return 1
    with atomic.directory(args.out) as tmp:
        summary, files = make(log, tmp)
    print(json.dumps({"out": str(Path(args.out) / "index.html"), "figures": files, **summary}, indent=2))
    return 3 if log.damage else 0


if __name__ == "__main__":
    sys.exit(main())
