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

from . import __version__, atomic, logio, types  # noqa: E402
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


MODE_COLOURS = {"homography": "#fff3c4", "luminance": "#cfe3ff", "hold": "#ffd0d0", "converged": "#d4f5d4", "stopped": "#e0e0e0",
                "acquiring": "#e8d8f4"}


class Run:
    """One streamed pass over a log: the controller's statuses, twists and configuration,
    the simulator's poses, the first and last image and the taught one (images are big:
    only those three are kept)."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.status, self.twist, self.pose, self.config = [], [], [], None
        self.first_image = self.last_image = self.desired = None
        self.events = 0
        self.channels = set()
        show = progress and sys.stderr.isatty()
        with logio.Reader(path) as r:
            self.size = r.size
            last = -1
            for ev in r:
                self.events += 1
                self.channels.add(ev.channel)
                if show and r.size and (100 * r.pos // r.size) // 10 != last // 10:
                    last = 100 * r.pos // r.size
                    print(f"\rreading {path}: {last}%", end="", file=sys.stderr, flush=True)
                m = types.decode(ev.data)
                if m is None:
                    continue
                if isinstance(m, types.status_t):
                    self.status.append(m)
                elif isinstance(m, types.twist_t):
                    self.twist.append(m)
                elif isinstance(m, types.pose_t):
                    self.pose.append(m)
                elif isinstance(m, types.config_t):
                    self.config = self.config or m
                elif isinstance(m, types.image_t):
                    if ev.channel == "PHOMO_DESIRED":
                        self.desired = self.desired or m
                    else:
                        self.first_image = self.first_image or m
                        self.last_image = m
            self.damage = list(r.damage)
        if show:
            print(file=sys.stderr)

    def phomo(self):
        return bool(self.status or self.twist or self.pose or self.first_image)


def mode_spans(t, modes):
    """(start, end, name) of every run of one mode, times in s."""
    out, i = [], 0
    while i < len(modes):
        j = i
        while j + 1 < len(modes) and modes[j + 1] == modes[i]:
            j += 1
        end = t[j + 1] if j + 1 < len(t) else t[j]
        out.append((t[i], end, types.MODES.get(modes[i], str(modes[i]))))
        i = j + 1
    return out


def shade(ax, spans, legend=True):
    seen = set()
    for a, b, name in spans:
        if name in MODE_COLOURS:
            ax.axvspan(a, b, color=MODE_COLOURS[name], lw=0, zorder=0,
                       label=name if legend and name not in seen else None)
            seen.add(name)


def pose_errors(p):
    """Translation (m) and rotation (deg) of the camera from its desired pose."""
    R, Rd = rotation(p.cMo_tu), rotation(p.desired_cMo_tu)
    c, cd = -R.T @ np.asarray(p.cMo_t), -Rd.T @ np.asarray(p.desired_cMo_t)
    dR = R @ Rd.T
    ang = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    return float(np.linalg.norm(c - cd)), float(ang)


def names_norm(method):
    return "e" if method == "homography" else "s - s*"


def verdict(run):
    """What the first screen says: did it work, how well, how fast, what went wrong."""
    frames = [s for s in run.status if s.image_utime != 0]
    v = {"frames": len(frames), "converged": False}
    if run.status:
        conv = [s for s in frames if s.mode == types.status_t.MODE_CONVERGED]
        v["converged"] = bool(conv)
        if conv:
            v["converged_at_iteration"] = int(conv[0].iteration)
            v["converged_after_s"] = (conv[0].utime - frames[0].utime) / 1e6
        v["run_s"] = ((frames[-1].utime - frames[0].utime) / 1e6) if frames else 0.0
        v["iterations"] = int(max(s.iteration for s in run.status))
        v["deadline_misses"] = int(max(s.deadline_misses for s in run.status))
        v["images_rejected"] = int(max(s.images_rejected for s in run.status))
        v["allocations"] = int(max(s.allocations for s in run.status))
        faults = {}
        # the watchdog holds before the first image and after the last are the plant not
        # running yet (or any more), not faults of the run
        lo = frames[0].utime if frames else 0
        hi = frames[-1].utime if frames else 0
        for s in run.status:
            if s.fault and lo <= s.utime <= hi:
                name = types.FAULTS.get(s.fault, str(s.fault))
                faults[name] = faults.get(name, 0) + 1
        v["faults"] = faults
        v["last_mode"] = types.MODES.get(run.status[-1].mode, "?")
        last_frame = frames[-1] if frames else None
        if last_frame is not None:
            v["final_error_norm"] = float(last_frame.error_norm)
            v["final_ssd"] = float(last_frame.ssd)
        if frames:
            lat = np.array([s.total_us for s in frames]) / 1e3
            v["latency_ms_p50"] = float(np.median(lat))
            v["latency_ms_p99"] = float(np.percentile(lat, 99))
            # the served frames' age when their twist went out (issue 21), and what was skipped
            age = np.array([getattr(s, "image_age_us", 0.0) for s in frames if s.fault == 0]) / 1e3
            if age.size:
                v["image_age_ms_p50"] = float(np.median(age))
                v["image_age_ms_max"] = float(age.max())
            for k in ("frames_dropped", "old_frames", "foreign_images"):
                v[k] = int(max(getattr(s, k, 0) for s in run.status))
    if run.pose:
        v["final_translation_error_m"], v["final_rotation_error_deg"] = pose_errors(run.pose[-1])
    v["log_damage"] = [d.as_dict() for d in run.damage]
    return v


def explain(v):
    """A few words on why, from the counters (the page's second line)."""
    why = []
    f = v.get("faults", {})
    if v.get("deadline_misses"):
        why.append(f"{v['deadline_misses']} deadline misses")
    for k, what in (("frames_dropped", "frames dropped for a newer one"), ("old_frames", "frames refused as old"),
                    ("foreign_images", "frames from a second camera")):
        if v.get(k):
            why.append(f"{v[k]} {what}")
    for name in ("ambiguous_goal", "foreign_publisher", "second_camera", "old_frame", "goal_mismatch", "not_aligned", "acquiring",
                 "ill_conditioned", "damped", "fallback_desired", "exposure", "no_structure", "size", "layout", "decode", "stale_frame", "deadline"):
        if f.get(name):
            why.append(f"{name} on {f[name]} status messages")
    if not v["converged"]:
        if v.get("final_translation_error_m") is not None:
            why.append(f"the camera ended {1e3 * v['final_translation_error_m']:.1f} mm and "
                       f"{v['final_rotation_error_deg']:.2f} deg from the goal")
        if v.get("last_mode"):
            why.append(f"last mode: {v['last_mode']}")
    if v.get("log_damage"):
        why.append(f"the log is damaged in {len(v['log_damage'])} places (skipped)")
    return "; ".join(why) or "no fault, no miss"


def make(run, out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = []

    def save(fig, name, caption):
        fig.tight_layout()
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        figs.append((name, caption))

    st = [s for s in run.status if s.image_utime != 0]
    tw = [t for t in run.twist if t.image_utime != 0]
    # time 0: the first frame (the watchdog holds before it are the plant not started yet)
    t0 = st[0].utime if st else (run.status[0].utime if run.status else (run.twist[0].utime if run.twist else 0))
    summary = verdict(run)
    spans = []
    shown = [s for s in run.status if s.utime >= t0 - 100000]  # from 0.1 s before the first frame
    if shown:
        ts = np.array([(s.utime - t0) / 1e6 for s in shown])
        spans = mode_spans(ts, [s.mode for s in shown])
    if st:
        t = np.array([(s.utime - t0) / 1e6 for s in st])
        n = st[0].nfeatures
        err = np.array([s.error[:n] for s in st])
        method = st[0].method
        dof = None
        if run.config is not None:
            try:
                dof = json.loads(run.config.settings_json).get("dof")
            except ValueError:
                pass
        names = types.error_labels(method, n, dof)
        what, resid = types.error_title(method)
        summary["error_labels"] = names
        summary["error_kind"] = what
        fig, ax = plt.subplots(1, 2, figsize=(13, 4.4))
        for i in range(n):
            ax[0].plot(t, err[:, i], label=names[i])
            ax[1].semilogy(t, np.abs(err[:, i]) + 1e-16, label=names[i])
        ssd = np.array([s.ssd for s in st])
        if (ssd >= 0).any():
            ax2 = ax[1].twinx()
            ax2.semilogy(t[ssd >= 0], ssd[ssd >= 0], "k:", lw=1, label=f"{resid} (right axis)")
            ax2.set_ylabel(resid)
            ax2.legend(loc="upper right", fontsize=8)
        ax[0].set(title=what[0].upper() + what[1:], xlabel="time (s)", ylabel="error")
        ax[1].set(title=f"|{names_norm(method)}|, log scale", xlabel="time (s)", ylabel="|error|")
        for a in ax:
            shade(a, spans)
            a.grid(alpha=0.3)
        ax[0].legend(fontsize=8, ncol=2, loc="best")
        ax[1].legend(fontsize=8, ncol=2, loc="lower left")
        save(fig, "errors.png", f"{what[0].upper() + what[1:]} against time; shaded: "
                                + ("the homography mode (yellow), " if method == "homography" else
                                   "" if method in ("patch", "moments") else "the luminance phase (blue), ")
                                + "holds (red), converged (green).")

        lat = np.array([s.total_us for s in st]) / 1e3
        dl = st[0].deadline_us / 1e3
        miss = lat > dl
        fig, ax = plt.subplots(figsize=(13, 3.8))
        ax.plot(t, lat, lw=0.8, label="image arrival to twist published")
        ax.axhline(dl, color="r", ls="--", label=f"deadline {dl:g} ms")
        if miss.any():
            ax.plot(t[miss], lat[miss], "rx", label=f"misses ({miss.sum()})")
        ax.set(title="Per-frame latency in the controller", xlabel="time (s)", ylabel="ms", yscale="log")
        shade(ax, spans, legend=False)
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
        save(fig, "latency.png", "Controller latency per frame (monotonic clock), with the deadline and the misses.")

        fig, ax = plt.subplots(2, 1, figsize=(13, 5.8), sharex=True)
        cond = np.array([s.condition if s.condition > 0 else np.nan for s in st])
        ax[0].semilogy(t, cond, label="cond of the matrix solved")
        held = np.array([s.mode == types.status_t.MODE_HOLD for s in st])
        if held.any():
            top = np.nanmax(cond) if np.isfinite(cond).any() else 1.0
            ax[0].plot(t[held], np.full(held.sum(), top), "rv", ms=4, label=f"hold ({held.sum()} frames: no solve)")
        ax[0].set(title="Condition number (Lhat, or the luminance H)", ylabel="cond")
        ax[0].legend(fontsize=8, loc="upper right")
        ts = np.array([(s.utime - t0) / 1e6 for s in shown])
        ax[1].step(ts, [s.mode for s in shown], where="post")
        ax[1].set_yticks(sorted(types.MODES), [types.MODES[k] for k in sorted(types.MODES)])
        ax[1].set(title="Controller mode", xlabel="time (s)")
        for a in ax:
            shade(a, spans, legend=False)
            a.grid(alpha=0.3)
        save(fig, "condition_modes.png", "Condition number and the mode switches; holds marked (no matrix is solved in "
                                         "a hold).")
    if tw:
        t = np.array([(x.utime - t0) / 1e6 for x in tw])
        lin = np.array([x.linear for x in tw])
        ang = np.array([x.angular for x in tw])
        fig, ax = plt.subplots(1, 2, figsize=(13, 4.2))
        for i, c in enumerate("xyz"):
            ax[0].plot(t, lin[:, i], label=f"v{c}")
            ax[1].plot(t, ang[:, i], label=f"w{c}")
        ax[0].set(title="Commanded linear velocity (camera frame)", xlabel="time (s)", ylabel="m/s")
        ax[1].set(title="Commanded angular velocity (camera frame)", xlabel="time (s)", ylabel="rad/s")
        for a in ax:
            shade(a, spans)
            a.legend(fontsize=8, loc="best")
            a.grid(alpha=0.3)
        save(fig, "velocities.png", "The twists the controller published; shaded as above.")
    po = run.pose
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
        ax.set(title=f"Camera centre in the target frame\n(area to the straight line {area:.4f} m^2)",
               xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
        ax.legend(fontsize=8)
        save(fig, "path.png", "The camera's path (ground truth) against the straight line, with the geodesic-area metric.")
        summary.update({"path_length_m": float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
                        "geodesic_area_m2": area})
    imgs = [(m, n) for m, n in ((run.first_image, "first image"), (run.last_image, "last image"),
                                (run.desired, "desired (taught) image")) if m is not None]
    arrays = {n: image_array(m) for m, n in imgs}
    arrays = {n: a for n, a in arrays.items() if a is not None}
    if arrays:
        panels = list(arrays.items())
        ref = arrays.get("desired (taught) image")
        last = arrays.get("last image")
        diff = ref is not None and last is not None and ref.shape == last.shape
        full = 65535.0 if any(a.dtype != np.uint8 for a in arrays.values()) else 255.0
        fig, ax = plt.subplots(1, len(panels) + diff, figsize=(4.6 * (len(panels) + diff), 4))
        ax = np.atleast_1d(ax)
        for a, (n, img) in zip(ax, panels):
            a.imshow(img, cmap="gray", vmin=0, vmax=full)
            a.set_title(n)
        if diff:
            d = ax[-1].imshow(last.astype(float) - ref.astype(float), cmap="RdBu", vmin=-full, vmax=full)
            ax[-1].set_title("last - desired")
            fig.colorbar(d, ax=ax[-1], fraction=0.04, label="intensity difference")
        for a in ax:
            a.axis("off")
        save(fig, "images.png", "First and last images, the taught image, and last minus desired"
                                + (" (unaligned: the light of the last frame included)." if run.status and
                                   run.status[-1].method in ("homography", "patch") else
                                   " (the residual the luminance phase drives to zero)." if run.status and
                                   run.status[-1].method in ("luminance", "hybrid") else "."))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    ok = summary["converged"]
    head = "CONVERGED" if ok else "NOT CONVERGED"
    colour = "#1b7f1b" if ok else "#b01c1c"
    facts = []
    if "converged_at_iteration" in summary:
        facts.append(f"at iteration {summary['converged_at_iteration']} ({summary['converged_after_s']:.2f} s)")
    if "final_translation_error_m" in summary:
        facts.append(f"final pose error {1e3 * summary['final_translation_error_m']:.3f} mm, "
                     f"{summary['final_rotation_error_deg']:.4f} deg")
    if "iterations" in summary:
        facts.append(f"{summary['iterations']} iterations in {summary['run_s']:.2f} s")
    if summary.get("faults") == {} and "iterations" in summary:
        facts.append("no fault during the run")
    if "deadline_misses" in summary:
        facts.append(f"{summary['deadline_misses']} deadline misses (latency p50 {summary.get('latency_ms_p50', 0):.2f} ms, "
                     f"p99 {summary.get('latency_ms_p99', 0):.2f} ms)")
    faults = ", ".join(f"{k} x{v}" for k, v in summary.get("faults", {}).items()) or "none"
    cfg_rows = ""
    if run.config is not None:
        try:
            settings = json.loads(run.config.settings_json)
        except ValueError:
            settings = {}
        cfg_rows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(json.dumps(v))}</td></tr>"
                           for k, v in settings.items())
        cfg = (f"<h2>Configuration</h2><p>{html.escape(run.config.source)} (taught: "
               f"{html.escape(run.config.desired_dir)})</p><table>{cfg_rows}</table>")
        if run.config.text:
            cfg += f"<details><summary>file text</summary><pre>{html.escape(run.config.text)}</pre></details>"
    else:
        cfg = "<h2>Configuration</h2><p>not in the log (no PHOMO_CONFIG message: an older controller?)</p>"
    damage = "".join(f"<p><b>Log damaged at byte {d.offset}: {html.escape(d.error)}</b>; {d.skipped} bytes skipped, "
                     "everything readable around it is shown.</p>" for d in run.damage)
    rows = "\n".join(f'<h3>{html.escape(c)}</h3><img src="{n}" style="max-width:100%">' for n, c in figs)
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>phomo run: {head}</title>"
            "<style>body{font-family:sans-serif;max-width:1400px;margin:auto}td{padding:2px 10px}"
            "table{border-collapse:collapse}tr:nth-child(odd){background:#f4f4f4}</style></head><body>"
            f"<h1 style='color:{colour}'>{head}</h1><p style='font-size:120%'>{html.escape('; '.join(facts))}</p>"
            f"<p><b>Faults:</b> {html.escape(faults)}. <b>Why:</b> {html.escape(explain(summary))}.</p>{damage}"
            f"<p>{html.escape(run.path)}: {run.events} events. Raw figures: <a href='summary.json'>summary.json</a>.</p>"
            f"{cfg}<h2>Figures</h2>{rows}</body></html>\n")
    (out / "index.html").write_text(page)
    return summary, [n for n, _ in figs]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--version"]:
        print(f"phomo-plot {__version__}")
        return 0
    if argv and argv[0] in ("tune", "study"):
        p = argparse.ArgumentParser(prog=f"phomo-plot {argv[0]}",
                                    description="The figures of phomo-tune (tune DIR) or phomo-study (study DIR...), "
                                                "drawn from the data they wrote.")
        p.add_argument("dirs", nargs="+", metavar="DIR", help="result directories (phomo-tune --out, or phomo-study --out)")
        args = p.parse_args(argv[1:])
        from . import figures
        done = {}
        try:
            for d in args.dirs:
                done[d] = figures.tune(d) if argv[0] == "tune" else figures.study(d)
        except (OSError, ValueError, KeyError) as e:
            print(f"phomo-plot {argv[0]}: {d}: {e}", file=sys.stderr)
            return 1
        print(json.dumps(done, indent=2))
        return 0
    p = argparse.ArgumentParser(prog="phomo-plot", description="The report of a phomo run (index.html with the "
                                "verdict first, and its figures), or the figures of phomo-tune / phomo-study.",
                                usage="phomo-plot LOG --out DIR | phomo-plot tune DIR | phomo-plot study DIR...",
                                epilog="exit status: 0 done; 1 the log cannot be read or holds no controller frames; "
                                       "2 usage; 3 done, but the log was damaged (skipped and reported). The report is "
                                       "built beside OUT and renamed into place: a killed run leaves OUT as it was.")
    p.add_argument("log", metavar="LOG", help="the LCM log of a run (make demo: out/demo/run.lcmlog)")
    p.add_argument("--out", required=True, metavar="DIR", help="the report's directory (index.html and figures)")
    args = p.parse_args(argv)
    try:
        run = Run(args.log, progress=True)
    except OSError as e:
        print(f"phomo-plot: {e.filename or args.log}: {e.strerror or e}", file=sys.stderr)
        return 1
    for d in run.damage:
        print(f"phomo-plot: {run.path}: damaged at byte {d.offset} ({d.error}), skipped {d.skipped} bytes", file=sys.stderr)
    if not run.phomo():
        print(f"phomo-plot: {run.path}: no phomo messages in {run.events} readable events: no report written",
              file=sys.stderr)
        return 1
    with atomic.directory(args.out) as tmp:
        summary, files = make(run, tmp)
    print(json.dumps({"out": str(Path(args.out) / "index.html"), "figures": files, **summary}, indent=2))
    return 3 if run.damage else 0


if __name__ == "__main__":
    sys.exit(main())
