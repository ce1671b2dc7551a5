"""phomo-monitor: a live view of a running controller, from its LCM channels.

Subscribes to PHOMO_STATUS, PHOMO_TWIST and PHOMO_CONFIG (and, with --picture, to the
images, the newest only), with bounded receive queues (an old message is dropped rather than
queued), and redraws at a bounded rate: attaching it does not disturb the loop. Shows the
verdict (converged, servoing, holding and why, degraded, no controller), the mode, the
feature errors, the twist, the frame time against the deadline, faults, and who publishes
twists. --picture draws what the camera sees, the taught image, their difference after the
controller's alignment, the error and the twist into a PNG (picture.py), live or, with --log,
from a recorded log at its own pace.
"""
import argparse
import json
import select
import sys
import time
from collections import Counter, deque
from pathlib import Path

import lcm
import numpy as np

from . import __version__, types

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"


class State:
    def __init__(self):
        self.status = None
        self.twist = None
        self.config = None
        self.settings = {}
        self.statuses = 0
        self.twists = 0
        self.last_status_wall = None
        self.instances = Counter()
        self.faults = Counter()
        self.latency = deque(maxlen=200)  # total_us of the last frames
        self.ever_converged = False

    def on_status(self, m):
        self.status = m
        self.statuses += 1
        self.last_status_wall = time.monotonic()
        if m.fault:
            self.faults[types.FAULTS.get(m.fault, str(m.fault))] += 1
        if m.image_utime != 0:
            self.latency.append(m.total_us)
        self.ever_converged = self.ever_converged or m.mode == types.status_t.MODE_CONVERGED

    def on_twist(self, m):
        self.twist = m
        self.twists += 1
        self.instances[m.instance] += 1

    def on_config(self, m):
        self.config = m
        try:
            self.settings = json.loads(m.settings_json)
        except ValueError:
            self.settings = {}

    def verdict(self, now, stale_s=1.0):
        s = self.status
        if s is None:
            return "no controller heard"
        if now - self.last_status_wall > stale_s:
            return f"no controller heard for {now - self.last_status_wall:.1f} s"
        if len([i for i, n in self.instances.items() if n > 0]) > 1:
            return "TWO CONTROLLERS publish twists"
        mode = types.MODES.get(s.mode, str(s.mode))
        fault = types.FAULTS.get(s.fault, str(s.fault)) if s.fault else None
        if s.mode == types.status_t.MODE_CONVERGED:
            return "converged"
        if s.mode == types.status_t.MODE_HOLD:
            if self.ever_converged:  # a plant that stops after convergence leaves the watchdog's hold
                return f"converged, then holding: {fault or 'hold'}"
            return f"holding: {fault or 'hold'}"
        if s.mode == types.status_t.MODE_STOPPED:
            return "stopped"
        if s.mode == types.status_t.MODE_ACQUIRING:  # a hold: zero twists while the search runs
            return f"searching for the taught image (search {int(s.acquisitions)}, beside the frame path)"
        if fault:
            return f"servoing ({mode}), degraded: {fault}"
        return f"servoing ({mode})"

    def snapshot(self, now):
        s, t = self.status, self.twist
        out = {"verdict": self.verdict(now), "statuses": self.statuses, "twists": self.twists,
               "ever_converged": self.ever_converged, "faults": dict(self.faults),
               "twist_instances": [types.instance_hex(i) for i in self.instances]}
        if s is not None:
            n = s.nfeatures
            names = types.error_labels(s.method, n, self.settings.get("dof"))
            out.update({"mode": types.MODES.get(s.mode, str(s.mode)), "iteration": int(s.iteration),
                        "method": s.method, "error_kind": types.error_title(s.method)[0],
                        "fault": types.FAULTS.get(s.fault, str(s.fault)) if s.fault else None,
                        "errors": dict(zip(names, list(s.error[:n]))),
                        "error_norm": s.error_norm, "ssd": s.ssd, "condition": s.condition,
                        "deadline_ms": s.deadline_us / 1e3, "deadline_misses": int(s.deadline_misses),
                        "images_rejected": int(s.images_rejected), "allocations": int(s.allocations),
                        "acquisitions": int(s.acquisitions), "acquisition_ms": s.acquisition_us / 1e3})
            if self.latency:
                lat = np.array(self.latency) / 1e3
                out.update({"frame_ms_last": float(lat[-1]), "frame_ms_p50": float(np.median(lat)),
                            "frame_ms_p99": float(np.percentile(lat, 99))})
        if t is not None:
            out["twist"] = {"linear": list(t.linear), "angular": list(t.angular), "status": t.status}
        if self.settings:
            out["config"] = {k: self.settings.get(k) for k in ("method", "features", "dof", "gain", "lhat", "weight")}
        return out


def render(snap):
    """The terminal screen: verdict first."""
    lines = [f"phomo-monitor    {snap['verdict'].upper()}", ""]
    if "mode" in snap:
        lines.append(f"mode {snap['mode']:<10} iteration {snap['iteration']:<7} fault {snap['fault'] or '-'}")
        errs = "  ".join(f"{k} {v:+.2e}" for k, v in snap["errors"].items())
        lines.append(f"{snap['error_kind']}:  {errs}")
        resid = "residual^2" if snap.get("method") in ("homography", "patch") else "ssd"
        lines.append(f"|e| {snap['error_norm']:.3e}   {resid} {snap['ssd']:.3g}   cond {snap['condition']:.3g}")
        if "frame_ms_p50" in snap:
            lines.append(f"frame {snap['frame_ms_last']:.2f} ms (p50 {snap['frame_ms_p50']:.2f}, p99 "
                         f"{snap['frame_ms_p99']:.2f}) of {snap['deadline_ms']:.1f} ms   misses {snap['deadline_misses']}"
                         f"   rejected {snap['images_rejected']}   allocations {snap['allocations']}")
        if snap.get("acquisitions"):
            lines.append(f"searches {snap['acquisitions']} (beside the frame path; the last took "
                         f"{snap['acquisition_ms']:.1f} ms)")
    if "twist" in snap:
        lin, ang = snap["twist"]["linear"], snap["twist"]["angular"]
        lines.append("twist v " + " ".join(f"{x:+.4f}" for x in lin) + " m/s   w " + " ".join(f"{x:+.4f}" for x in ang)
                     + f" rad/s   status {snap['twist']['status']}")
    if snap.get("faults"):
        lines.append("faults seen: " + ", ".join(f"{k} x{v}" for k, v in snap["faults"].items()))
    if "config" in snap:
        lines.append("config: " + ", ".join(f"{k} {v}" for k, v in snap["config"].items()))
    lines.append(f"publishers of twists: {', '.join(snap['twist_instances']) or '-'}")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(prog="phomo-monitor", description=__doc__.splitlines()[0],
                                epilog="Without a terminal (or with --json) it prints one line (or JSON object) per "
                                       "refresh. Exit status 0; 2 usage.")
    p.add_argument("--version", action="version", version=f"phomo-monitor {__version__}")
    p.add_argument("--lcm-url", default=URL, help=f"LCM URL (default {URL})")
    p.add_argument("--rate", type=float, default=4.0, help="refreshes per second, at most (default 4)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print the state as JSON (each refresh, and at the end)")
    p.add_argument("--status-channel", default="PHOMO_STATUS", help="status channel (default PHOMO_STATUS)")
    p.add_argument("--twist-channel", default="PHOMO_TWIST", help="twist channel (default PHOMO_TWIST)")
    p.add_argument("--config-channel", default="PHOMO_CONFIG", help="configuration channel (default PHOMO_CONFIG)")
    p.add_argument("--image-channel", default="PHOMO_IMAGE", help="image channel, for --picture (default PHOMO_IMAGE)")
    p.add_argument("--picture", metavar="PNG", help="draw the picture (current, taught, their difference after the "
                   "alignment, error, twist) into PNG at the refresh rate; needs --desired")
    p.add_argument("--desired", metavar="DIR", help="the taught directory the controller runs with (phomo-ctl --teach)")
    p.add_argument("--log", metavar="LOG", help="read a recorded LCM log instead, at its own pace: with --picture, a "
                   "picture every --every statuses (PNG-K.png beside PNG, K the status count) and the last at PNG")
    p.add_argument("--every", type=int, default=10, help="with --log: a picture every N statuses (default 10)")
    a = p.parse_args(argv)
    if not (0 < a.rate <= 50):
        p.error("--rate must be in (0, 50]")
    if a.every < 1:
        p.error("--every must be positive")
    if a.picture and not a.desired:
        p.error("--picture needs --desired DIR (the taught image and camera)")
    pic = None
    if a.picture:
        from .picture import Picture
        try:
            pic = Picture(a.desired)
        except (OSError, ValueError, AttributeError) as e:
            p.error(f"--desired: {e}")
    if a.log:
        return from_log(a, pic)
    lc = lcm.LCM(a.lcm_url)
    st = State()
    subs = [(a.status_channel, st.on_status, types.status_t), (a.twist_channel, st.on_twist, types.twist_t),
            (a.config_channel, st.on_config, types.config_t)]
    if pic is not None:
        subs += [(a.status_channel, lambda m: pic.on_status(m, st.settings.get("dof")), types.status_t),
                 (a.twist_channel, pic.on_twist, types.twist_t), (a.image_channel, pic.on_image, types.image_t)]
    for channel, fn, cls in subs:
        def handler(_c, data, fn=fn, cls=cls):
            try:
                fn(cls.decode(data))
            except Exception:  # a message that does not decode is not ours to show
                pass
        sub = lc.subscribe(channel, handler)
        # bounded: old messages dropped, never queued without end (images: the newest only; the
        # small messages 256 deep, 10 s of a 25 Hz controller, so that a monitor starved by a
        # loaded machine for a moment still counts every status: 8 dropped some under two studies)
        sub.set_queue_capacity(1 if channel == a.image_channel and cls is types.image_t else 256)
    # subscribed: what is published from now on is shown (scripts wait for this line)
    print(f"phomo-monitor: listening on {a.lcm_url or 'the default LCM URL'} ({a.status_channel}, {a.twist_channel}, "
          f"{a.config_channel})", file=sys.stderr, flush=True)
    tty = sys.stdout.isatty() and not a.json
    start = time.monotonic()
    next_draw = start
    try:
        while True:
            now = time.monotonic()
            if a.duration and now - start >= a.duration:
                break
            timeout = max(0.0, min(next_draw - now, 0.1))
            for _ in range(200):  # whatever is waiting, then draw: handling is cheap, drawing is bounded
                if not select.select([lc.fileno()], [], [], timeout)[0]:
                    break
                lc.handle()
                timeout = 0.0
            now = time.monotonic()
            if now >= next_draw:
                next_draw = now + 1.0 / a.rate
                snap = st.snapshot(now)
                if pic is not None:
                    snap["picture"] = pic.draw(a.picture)
                if tty:
                    sys.stdout.write("\x1b[H\x1b[2J" + render(snap) + "\n")
                elif a.json:
                    print(json.dumps(snap), flush=True)
                else:
                    print(render(snap).splitlines()[0].replace("phomo-monitor    ", "") +
                          (f" | mode {snap.get('mode')} it {snap.get('iteration')} |e| {snap.get('error_norm', 0):.2e}"
                           if "mode" in snap else ""), flush=True)
                sys.stdout.flush()
    except KeyboardInterrupt:
        pass
    except BrokenPipeError:
        return 0
    if a.json:
        print(json.dumps({"final": st.snapshot(time.monotonic())}), flush=True)
    return 0


def from_log(a, pic):
    """The state (and the pictures) from a recorded log, event by event, as fast as it reads."""
    from . import logio
    st = State()
    drawn = []
    stem = Path(a.picture) if a.picture else None
    try:
        reader = logio.Reader(a.log)
    except OSError as e:
        print(f"phomo-monitor: {e}", file=sys.stderr)
        return 1
    n = 0
    for ev in reader:
        for channel, fn, cls in ((a.status_channel, st.on_status, types.status_t), (a.twist_channel, st.on_twist, types.twist_t),
                                 (a.config_channel, st.on_config, types.config_t), (a.image_channel, None, types.image_t)):
            if ev.channel != channel:
                continue
            try:
                m = cls.decode(ev.data)
            except Exception:
                break
            if fn is not None:
                fn(m)
            if pic is not None:
                if cls is types.image_t:
                    pic.on_image(m)
                elif cls is types.twist_t:
                    pic.on_twist(m)
                elif cls is types.status_t:
                    pic.on_status(m, st.settings.get("dof"))
                    n += 1
                    if n % a.every == 0:
                        d = pic.draw(stem.with_name(f"{stem.stem}-{n:06d}{stem.suffix}"))
                        drawn.append(d)
                        if a.json:
                            print(json.dumps({"picture": d}), flush=True)
            break
    reader.close()
    final = st.snapshot(time.monotonic())
    if pic is not None:
        final["picture"] = pic.draw(stem)
        final["pictures"] = len(drawn) + 1
    for d in reader.damage:
        print(f"phomo-monitor: {a.log}: damaged at byte {d.offset}: skipped {d.skipped} bytes ({d.error})", file=sys.stderr)
    if a.json:
        print(json.dumps({"final": final}), flush=True)
    else:
        print(render(final))
    return 0


if __name__ == "__main__":
    sys.exit(main())
