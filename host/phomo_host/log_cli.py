"""phomo-log: info, export and compare for the LCM logs of phomo runs."""
import argparse
import csv
import json
import os
import sys
from collections import Counter, defaultdict

import numpy as np

from . import __version__, atomic, logio, types


def _seq(msg):
    """Sequence number of a message where it has one (image metadata, twist, status, pose)."""
    if isinstance(msg, types.image_t):
        for m in msg.metadata:
            if m.key == "seq" and m.n == 8:
                return int.from_bytes(bytes(m.value), "little")
        return None
    for name in ("image_seq", "seq"):
        v = getattr(msg, name, None)
        if v is not None:
            return v if v >= 0 else None
    return None


def _pct(values):
    a = np.asarray(values, float)
    if a.size == 0:
        return None
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def summarize(path):
    """Per channel: type, count, rate, sizes, times, sequence gaps, undecodable messages;
    for PHOMO_STATUS the modes, faults, misses and timing. Streamed: one pass, only
    per-message numbers are kept, never the messages."""
    chans = {}
    with logio.Reader(path) as r:
        size = r.size
        for e in r:
            c = chans.setdefault(e.channel, {"t": [], "sizes": [], "kind": None, "seqs": [], "undecodable": 0,
                                             "modes": Counter(), "faults": Counter(), "misses": 0, "rejected": 0,
                                             "timing": {"decode_us": [], "step_us": [], "total_us": []},
                                             "status": False})
            c["t"].append(e.timestamp)
            c["sizes"].append(len(e.data))
            m = types.decode(e.data)
            if m is None:
                c["undecodable"] += 1
                continue
            c["kind"] = c["kind"] or type(m).__name__
            q = _seq(m)
            if q is not None:
                c["seqs"].append(q)
            if isinstance(m, types.status_t):
                c["status"] = True
                c["modes"][types.MODES.get(m.mode, str(m.mode))] += 1
                if m.fault:
                    c["faults"][types.FAULTS.get(m.fault, str(m.fault))] += 1
                c["misses"] = max(c["misses"], m.deadline_misses)
                c["rejected"] = max(c["rejected"], m.images_rejected)
                if m.image_utime != 0:
                    for k in c["timing"]:
                        c["timing"][k].append(getattr(m, k))
        damage = list(r.damage)
        events = r.events
    out = {"path": str(path), "bytes": size, "events": events,
           "damage": [d.as_dict() for d in damage], "skipped_bytes": sum(d.skipped for d in damage),
           "channels": {}}
    for name, c in sorted(chans.items()):
        t = np.array(c["t"], float)
        sizes = np.array(c["sizes"], float)
        seqs = c["seqs"]
        gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if b > a + 1)
        span = (t[-1] - t[0]) / 1e6 if len(t) > 1 else 0.0
        info = {"type": c["kind"] or "unknown", "count": len(t), "rate_hz": (len(t) - 1) / span if span > 0 else None,
                "bytes_mean": float(sizes.mean()), "bytes_max": int(sizes.max()),
                "first_s": t[0] / 1e6, "last_s": t[-1] / 1e6, "sequence_gaps": gaps,
                "undecodable": c["undecodable"]}
        if c["status"]:
            info["modes"] = dict(c["modes"])
            info["faults"] = dict(c["faults"])
            info["deadline_misses"] = c["misses"]
            info["images_rejected"] = c["rejected"]
            info["timing_us"] = {k: _pct(v) for k, v in c["timing"].items()}
        out["channels"][name] = info
    return out


def print_info(s):
    t0 = min((c["first_s"] for c in s["channels"].values()), default=0.0)
    print(f"{s['path']}: {s['events']} events, {s['bytes'] / 1e6:.1f} MB")
    for d in s["damage"]:
        print(f"  DAMAGED at byte {d['offset']}: {d['error']}; skipped {d['skipped_bytes']} bytes, read on past it")
    for name, c in s["channels"].items():
        rate = f"{c['rate_hz']:.1f} Hz" if c["rate_hz"] else "-"
        print(f"  {name:<14} {c['type']:<10} {c['count']:>7} msgs {rate:>10}  {c['bytes_mean'] / 1e3:8.1f} kB avg"
              f"  t {c['first_s'] - t0:.3f}..{c['last_s'] - t0:.3f} s  gaps {c['sequence_gaps']}"
              + (f"  undecodable {c['undecodable']}" if c["undecodable"] else ""))
        if "modes" in c:
            print(f"      modes: {c['modes']}  faults: {c['faults'] or 'none'}  deadline misses: {c['deadline_misses']}"
                  f"  images rejected: {c['images_rejected']}")
            for k, v in c["timing_us"].items():
                if v:
                    print(f"      {k:<9} p50 {v['p50']:8.1f}  p99 {v['p99']:8.1f}  max {v['max']:8.1f} us")


def _value(v):
    """A CSV cell: numbers and strings as they are, bytes as hex (short) or a size."""
    if isinstance(v, (bytes, bytearray)):
        return v.hex() if len(v) <= 16 else f"<{len(v)} bytes>"
    return v


def _flat(msg, prefix=""):
    """Every field of a message as a column; arrays flattened as name_0, name_1, ...;
    nested structs as name_0_field (an image's metadata: metadata_0_key, metadata_0_value,
    and for an 8-byte `seq` its integer value)."""
    row = {}
    for name in msg.__slots__:
        v = getattr(msg, name)
        key = prefix + name
        if name == "data" and isinstance(v, (bytes, bytearray, list)) and len(v) > 16:
            row[key] = f"<{len(v)} bytes>"
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                if hasattr(x, "__slots__"):
                    row.update(_flat(x, f"{key}_{i}_"))
                else:
                    row[f"{key}_{i}"] = _value(x)
        elif hasattr(v, "__slots__"):
            row.update(_flat(v, key + "_"))
        else:
            row[key] = _value(v)
    if isinstance(msg, types.image_metadata_t) and msg.key == "seq" and msg.n == 8:
        row[prefix + "seq"] = int.from_bytes(bytes(msg.value), "little")
    return row


def export(path, out, images=False):
    """One CSV per channel, streamed in two passes over the log (the columns of a channel
    first, then the rows), so the log is never held in memory. Returns the row counts and
    the damage skipped."""
    out.mkdir(parents=True, exist_ok=True)
    keys = defaultdict(dict)  # channel -> ordered set of columns
    with logio.Reader(path) as r:
        for e in r:
            m = types.decode(e.data)
            row = {"log_timestamp_us": None, **(_flat(m) if m is not None else {"bytes": None})}
            keys[e.channel].update(dict.fromkeys(row))
        damage = list(r.damage)
    files = {name: open(out / f"{name}.csv", "w", newline="") for name in keys}
    writers = {name: csv.DictWriter(f, fieldnames=list(keys[name])) for name, f in files.items()}
    for w in writers.values():
        w.writeheader()
    counts = defaultdict(int)
    show = sys.stderr.isatty()
    with logio.Reader(path) as r:
        for i, e in enumerate(r):
            m = types.decode(e.data)
            row = {"log_timestamp_us": e.timestamp}
            if m is None:
                row["bytes"] = len(e.data)
            else:
                row.update(_flat(m))
                if images and isinstance(m, types.image_t):
                    _save_image(m, out / "images" / f"{m.utime}.png")
            writers[e.channel].writerow(row)
            counts[e.channel] += 1
            if show and i % 500 == 0 and r.size:
                print(f"\rexporting: {100 * r.pos // r.size}%", end="", file=sys.stderr, flush=True)
    if show:
        print(file=sys.stderr)
    for f in files.values():
        f.close()
    return dict(counts), damage


def image_array(m):
    """A GRAY8 (or 16-bit) image message as a numpy array, rows top-down."""
    if m.pixelformat == types.image_t.PIXEL_FORMAT_GRAY:
        a = np.frombuffer(bytes(m.data), np.uint8)
        return a[: m.row_stride * m.height].reshape(m.height, m.row_stride)[:, : m.width]
    if m.pixelformat in (types.image_t.PIXEL_FORMAT_LE_GRAY16, types.image_t.PIXEL_FORMAT_BE_GRAY16):
        dt = "<u2" if m.pixelformat == types.image_t.PIXEL_FORMAT_LE_GRAY16 else ">u2"
        a = np.frombuffer(bytes(m.data), dt)
        return a[: m.row_stride // 2 * m.height].reshape(m.height, m.row_stride // 2)[:, : m.width]
    return None


def _save_image(m, path):
    from PIL import Image
    a = image_array(m)
    if a is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(a if a.dtype == np.uint8 else a.astype(np.uint16)).save(path)


def compare(a, b, channel="PHOMO_TWIST"):
    def twists(log):
        out = {}
        for e in log.channel(channel):
            m = types.decode(e.data)
            if m is not None and m.image_utime:
                out.setdefault(m.image_utime, m)
        return out
    ta, tb = twists(a), twists(b)
    common = sorted(set(ta) & set(tb))
    for u in common:
        x, y = ta[u], tb[u]
        fa = (tuple(x.linear), tuple(x.angular), x.status)
        fb = (tuple(y.linear), tuple(y.angular), y.status)
        if fa != fb:
            return {"identical": False, "compared": common.index(u), "first_difference": {
                "image_utime": u, "a": {"linear": fa[0], "angular": fa[1], "status": fa[2]},
                "b": {"linear": fb[0], "angular": fb[1], "status": fb[2]}},
                "only_in_a": len(set(ta) - set(tb)), "only_in_b": len(set(tb) - set(ta))}
    return {"identical": True, "compared": len(common), "only_in_a": len(set(ta) - set(tb)),
            "only_in_b": len(set(tb) - set(ta))}


EXIT_DAMAGED = 3  # the command did its work on what was readable; the log is damaged


def main(argv=None):
    p = argparse.ArgumentParser(prog="phomo-log", description="Inspect, export and compare phomo LCM logs.",
                                epilog="exit status: 0 done; 1 compare found a difference, or a file cannot be read; "
                                       "2 usage; 3 done, but a log was damaged (the damage was skipped and reported)")
    p.add_argument("--version", action="version", version=f"phomo-log {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("info", help="channels, rates, sizes, gaps; controller modes, faults, timing")
    i.add_argument("log", metavar="LOG", help="an LCM log (lcm-logger's, or phomo-ctl --replay's)")
    i.add_argument("--json", action="store_true", help="print JSON instead of text")
    x = sub.add_parser("export", help="one CSV per channel (and images as PNG)")
    x.add_argument("log", metavar="LOG", help="an LCM log")
    x.add_argument("--out", required=True, metavar="DIR", help="output directory (one CSV per channel), built aside and renamed")
    x.add_argument("--images", action="store_true", help="also every PHOMO_IMAGE frame as a PNG")
    c = sub.add_parser("compare", help="twist-by-twist comparison of two runs")
    c.add_argument("a", metavar="A", help="the reference log")
    c.add_argument("b", metavar="B", help="the log compared with it (twist by twist, by image time)")
    c.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = p.parse_args(argv)
    try:
        if args.cmd == "info":
            s = summarize(args.log)
            print(json.dumps(s, indent=2)) if args.json else print_info(s)
            return EXIT_DAMAGED if s["damage"] else 0
        if args.cmd == "export":
            with atomic.directory(args.out) as tmp:
                counts, damage = export(args.log, tmp, args.images)
            print(json.dumps({"csv": counts, "damage": [d.as_dict() for d in damage]}))
            return EXIT_DAMAGED if damage else 0
        a, b = (logio.read(x, channels={"PHOMO_TWIST"}) for x in (args.a, args.b))  # only twists kept
        r = compare(a, b)
        r["damage"] = {"a": [d.as_dict() for d in a.damage], "b": [d.as_dict() for d in b.damage]}
        if args.json:
            print(json.dumps(r, indent=2))
        elif r["identical"]:
            print(f"identical: {r['compared']} twists compared")
        else:
            d = r["first_difference"]
            print(f"differ at image_utime {d['image_utime']} (after {r['compared']} identical): a {d['a']} b {d['b']}")
        for name, log in (("a", a), ("b", b)):
            for d in log.damage:
                print(f"phomo-log: {log.path}: damaged at byte {d.offset} ({d.error}), skipped {d.skipped} bytes",
                      file=sys.stderr)
        if not r["identical"]:
            return 1
        return EXIT_DAMAGED if a.damage or b.damage else 0
    except BrokenPipeError:  # `phomo-log info LOG | head`: the reader has what it wanted
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as e:
        print(f"phomo-log: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
