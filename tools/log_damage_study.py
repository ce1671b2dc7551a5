"""Damages a copy of an LCM log in the ways disks and killed loggers do, again and again,
and counts what each reader recovers: phomo's (phomo_host.logio; phomo-ctl --replay reads
with the same rules) against lcm's own EventLog, which runs in a child process because
some damage makes it crash. Prints one JSON object.

    python3 tools/log_damage_study.py out/demo/run.lcmlog [--trials 60] [--seed 1]

Damage kinds: a length field or the sync word of one event set to a random value (the
data length 0x7FFFFFFF among them), a block of bytes overwritten across events, a torn
tail (the file cut at a random byte). Expected loss: the events whose bytes were touched.
"""
import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

from phomo_host import logio

LCM_CHILD = """
import sys, lcm
n = 0
try:
    for ev in lcm.EventLog(sys.argv[1], "r"):
        n += 1
except Exception:
    pass
print(n)
"""


def lcm_count(path):
    r = subprocess.run([sys.executable, "-c", LCM_CHILD, path], capture_output=True, text=True, timeout=600)
    return (int(r.stdout) if r.returncode == 0 and r.stdout.strip() else None), r.returncode


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log")
    p.add_argument("--trials", type=int, default=60)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    data = Path(a.log).read_bytes()
    with logio.Reader(a.log) as r:
        events = [(e.offset, e.offset + 28 + len(e.channel) + len(e.data)) for e in r]
        assert not r.damage, f"{a.log} is already damaged: {r.damage[:3]}"
    rng = random.Random(a.seed)
    kinds = ["data_length", "data_length_0x7fffffff", "channel_length", "sync", "block", "torn_tail"]
    tally = {k: {"trials": 0, "expected_events": 0, "phomo_events": 0, "phomo_extra_lost": 0, "lcm_events": 0,
                 "lcm_crashes": 0} for k in kinds}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "damaged.lcmlog")
        for t in range(a.trials):
            kind = kinds[t % len(kinds)]
            b = bytearray(data)
            k = rng.randrange(1, len(events) - 1)
            at, end = events[k]
            if kind == "data_length":
                b[at + 24:at + 28] = rng.getrandbits(32).to_bytes(4, "big")
                hit = {k}
            elif kind == "data_length_0x7fffffff":
                b[at + 24:at + 28] = (0x7FFFFFFF).to_bytes(4, "big")
                hit = {k}
            elif kind == "channel_length":
                b[at + 20:at + 24] = rng.choice([0, 0x7FFFFFFF, rng.getrandbits(32)]).to_bytes(4, "big")
                hit = {k}
            elif kind == "sync":
                b[at:at + 4] = rng.getrandbits(32).to_bytes(4, "big")
                hit = {k}
            elif kind == "block":  # 4 kB of garbage from a random byte
                s = rng.randrange(0, len(b) - 4096)
                b[s:s + 4096] = rng.randbytes(4096)
                hit = {i for i, (x, y) in enumerate(events) if x < s + 4096 and y > s}
            else:
                s = rng.randrange(events[1][0], len(b))
                del b[s:]
                hit = {i for i, (x, y) in enumerate(events) if y > s}
            Path(path).write_bytes(bytes(b))
            got = logio.read(path)
            want = len(events) - len(hit)
            n_lcm, rc = lcm_count(path)
            c = tally[kind]
            c["trials"] += 1
            c["expected_events"] += want
            c["phomo_events"] += len(got.events)
            c["phomo_extra_lost"] += max(0, want - len(got.events))
            c["lcm_events"] += n_lcm or 0
            c["lcm_crashes"] += n_lcm is None
    total = {k: sum(v[k] for v in tally.values()) for k in next(iter(tally.values()))}
    print(json.dumps({"log": a.log, "events": len(events), "bytes": len(data), "trials": a.trials, "seed": a.seed,
                      "by_kind": tally, "total": total}, indent=2))


if __name__ == "__main__":
    main()
