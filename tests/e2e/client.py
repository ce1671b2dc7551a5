"""A scripted LCM peer for the controller's end-to-end tests (run inside the test's
network namespace): publishes images or raw bytes on PHOMO_IMAGE and reports what comes
back on PHOMO_TWIST and PHOMO_STATUS as JSON on stdout."""
import json
import select
import sys
import time

import lcm
import numpy as np

from bot_core import image_t, image_metadata_t
from phomo import status_t, twist_t

URL = sys.argv[1]
lc = lcm.LCM(URL)
twists, statuses = [], []
lc.subscribe("PHOMO_TWIST", lambda c, d: twists.append(twist_t.decode(d)))
lc.subscribe("PHOMO_STATUS", lambda c, d: statuses.append(status_t.decode(d)))


def pump(seconds):
    end = time.time() + seconds
    while time.time() < end:
        if select.select([lc.fileno()], [], [], max(0.0, end - time.time()))[0]:
            lc.handle()


def image(pixels, utime, seq):
    m = image_t()
    m.utime = utime
    m.height, m.width = pixels.shape
    m.row_stride = m.width
    m.pixelformat = image_t.PIXEL_FORMAT_GRAY
    m.data = pixels.astype(np.uint8).tobytes()
    m.size = len(m.data)
    md = image_metadata_t()
    md.key, md.value = "seq", int(seq).to_bytes(8, "little")
    md.n = 8
    m.metadata, m.nmetadata = [md], 1
    return m.encode()


def wait_answer(utime, timeout=5.0):
    end = time.time() + timeout
    while time.time() < end:
        pump(0.01)
        for s in statuses:
            if s.image_utime == utime:
                return s
    return None


def read_pgm(path):
    data = open(path, "rb").read()
    parts = data.split(b"\n", 3)
    w, h = map(int, parts[1].split())
    return np.frombuffer(parts[3], np.uint8).reshape(h, w)


def status_json(s):
    return {"fault": s.fault, "mode": s.mode, "misses": s.deadline_misses, "in_row": s.misses_in_row,
            "rejected": s.images_rejected, "utime": s.image_utime}


def main():
    cmd = sys.argv[2]  # the controller is listening: the tests start it and wait for its start line
    if cmd == "sequence":  # publish the same frame N times, one at a time, stamped as a camera does
        img = read_pgm(sys.argv[3])
        n = int(sys.argv[4])
        out = []
        for k in range(1, n + 1):
            utime = time.monotonic_ns() // 1000  # the capture time on the monotonic clock
            lc.publish("PHOMO_IMAGE", image(img, utime, k))
            s = wait_answer(utime)
            out.append(status_json(s) if s else None)
        print(json.dumps(out))
    elif cmd == "bad":  # malformed messages, then a good frame
        img = read_pgm(sys.argv[3])
        good = image(img, 5000, 5)
        out = {}
        cases = {"truncated": good[: len(good) // 2], "wrong_fingerprint": b"\x00" * 8 + good[8:],
                 # fingerprint 8, utime 8, width, height, row_stride, pixelformat 4 each: size at 32
                 "oversized_size_field": good[:32] + b"\x7f\xff\xff\xff" + good[36:],
                 "empty": b""}
        for name, data in cases.items():
            before = len(statuses)
            lc.publish("PHOMO_IMAGE", data)
            pump(0.3)
            new = [s for s in statuses[before:] if s.fault == status_t.FAULT_DECODE]
            out[name] = status_json(new[0]) if new else None
            out[name + "_twist_zero"] = bool(twists) and all(v == 0 for v in list(twists[-1].linear) + list(twists[-1].angular))
        lc.publish("PHOMO_IMAGE", good)
        s = wait_answer(5000)
        out["then_good"] = status_json(s) if s else None
        print(json.dumps(out))
    elif cmd == "teach_bogus":  # frames that must not fix the taught size, then the good one
        img = read_pgm(sys.argv[3])
        good = image(img, 9000, 9)
        m = image_t.decode(good)
        m.width = m.height = m.row_stride = 46341  # 46341^2 pixels claimed, 1000 bytes sent
        m.data, m.size = bytes(1000), 1000
        lc.publish("PHOMO_IMAGE", m.encode())
        for k in range(10):
            m.width = m.height = m.row_stride = -1
            lc.publish("PHOMO_IMAGE", m.encode())
        small = np.add.outer(np.arange(16), np.arange(16)) * 8  # a smooth stray view (noise is refused)
        lc.publish("PHOMO_IMAGE", image(small, 9500, 95))
        pump(0.2)
        for k in range(12):
            lc.publish("PHOMO_IMAGE", image(img, 10000 + k, 100 + k))
            pump(0.05)
        print(json.dumps({"sent": 24}))
    elif cmd == "record":  # twists with their arrival time and statuses for S seconds; "first" after N twists
        end = time.time() + float(sys.argv[3])
        got, said = [], False
        lc.subscribe("PHOMO_TWIST", lambda c, d: got.append((time.monotonic_ns() // 1000, twist_t.decode(d))))
        print("ready", flush=True)
        while time.time() < end:
            if select.select([lc.fileno()], [], [], 0.01)[0]:
                lc.handle()
            if len(got) >= int(sys.argv[4]) and not said:
                print("first", flush=True)
                said = True
        s = statuses[-1] if statuses else None
        print(json.dumps({"twists": [{"arrival": a, "image_utime": t.image_utime, "status": t.status,
                                      "zero": all(v == 0 for v in list(t.linear) + list(t.angular))} for a, t in got],
                          "faults": sorted({x.fault for x in statuses}),
                          "statuses": [{"image_utime": x.image_utime, "fault": x.fault, "age": x.image_age_us,
                                        "total": x.total_us, "dropped": x.frames_dropped, "old": x.old_frames}
                                       for x in statuses],
                          "last": {"frames_dropped": s.frames_dropped, "old_frames": s.old_frames,
                                   "image_age_us": s.image_age_us} if s else None}))
    elif cmd == "flood":  # the same frame as fast as this process can publish for S seconds, stamped with the clock
        img = read_pgm(sys.argv[3])
        got = []
        lc.subscribe("PHOMO_TWIST", lambda c, d: got.append((time.monotonic_ns() // 1000, twist_t.decode(d))))
        end = time.time() + float(sys.argv[4])
        sent = 0
        while time.time() < end:
            sent += 1
            lc.publish("PHOMO_IMAGE", image(img, time.monotonic_ns() // 1000, sent))
            if select.select([lc.fileno()], [], [], 0)[0]:
                lc.handle()
        pump(0.5)
        s = statuses[-1] if statuses else None
        print(json.dumps({"sent": sent, "twists": [{"age_us": a - t.image_utime, "status": t.status}
                                                   for a, t in got if t.image_utime > 0],
                          "last": {"frames_dropped": s.frames_dropped, "old_frames": s.old_frames} if s else None}))
    elif cmd == "listen":  # record what arrives for S seconds
        pump(float(sys.argv[3]))
        print(json.dumps([{"status": t.status, "zero": all(v == 0 for v in list(t.linear) + list(t.angular)),
                           "utime": t.utime} for t in twists] + [{"mode": s.mode} for s in statuses[-1:]]))


main()
