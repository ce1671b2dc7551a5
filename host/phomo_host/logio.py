"""Reading LCM logs past damage, streamed.

The format (LCM's eventlog), per event, big-endian: int32 sync 0xEDA1DA01, int64 event
number, int64 timestamp (us), int32 channel length, int32 data length, channel, data.
lcm's own reader stops at the first damaged event (and crashes on a data length of
0x7FFFFFFF). This reader trusts an event's lengths only when they lead to the end of the
file, to the next event's sync word (a prefix of one in a torn tail), or to a header whose
sync word alone is damaged (up to four in a row); past a damaged event it scans for the next sync word whose
event checks out. One damaged event costs that event; every skipped region is reported.
The same rules as firmware/app/event_log.cpp (phomo-ctl --replay).
"""
import struct
import sys
from dataclasses import dataclass, field

SYNC = 0xEDA1DA01
_SYNC_BYTES = struct.pack(">I", SYNC)
_HEADER = struct.Struct(">Iqqii")
MAX_CHANNEL = 1024
_MAX_CHAIN = 4  # successive events whose sync word alone is damaged, looked through


@dataclass
class Event:
    eventnum: int
    timestamp: int  # us
    channel: str
    data: bytes
    offset: int = 0  # byte offset of the event's sync word


@dataclass
class Damage:
    offset: int   # first byte skipped
    skipped: int  # bytes skipped
    error: str    # why the event at offset was refused

    def as_dict(self):
        return {"offset": self.offset, "skipped_bytes": self.skipped, "error": self.error}


class Reader:
    """Iterates over the readable events of one log; `damage` fills as it goes."""

    def __init__(self, path):
        self.path = str(path)
        self._f = open(self.path, "rb", buffering=1 << 16)  # OSError names the file
        self.size = self._f.seek(0, 2)
        self.pos = 0
        self.damage = []
        self.events = 0

    def close(self):
        self._f.close()

    def _read(self, at, n):
        self._f.seek(at)
        return self._f.read(n)

    def _find(self, pattern, start):
        """Offset of the next `pattern` at or after `start`, -1 if none (read in 1 MB chunks)."""
        chunk = 1 << 20
        while start < self.size:
            b = self._read(start, chunk + len(pattern) - 1)
            i = b.find(pattern)
            if i >= 0:
                return start + i
            start += chunk
        return -1

    def __enter__(self):
        return self

    def __exit__(self, *a):
        self.close()

    @property
    def skipped_bytes(self):
        return sum(d.skipped for d in self.damage)

    def _check(self, at, depth=0):
        """(None, header) when the event at `at` can be read, else (why, None)."""
        size = self.size
        left = size - at
        if left < _HEADER.size:
            return f"truncated header ({left} bytes left)", None
        sync, num, ts, clen, dlen = _HEADER.unpack(self._read(at, _HEADER.size))
        if depth == 0 and sync != SYNC:
            return "no sync word", None
        if clen <= 0 or clen > MAX_CHANNEL:
            return f"channel length {clen} out of range", None
        if dlen < 0:
            return f"data length {dlen} negative", None
        end = at + _HEADER.size + clen + dlen
        if end > size:
            return f"event of {end - at} bytes runs past the end ({left} bytes left)", None
        ch = self._read(at + _HEADER.size, clen)
        if any(c < 0x20 or c == 0x7F for c in ch):
            return "channel name not printable", None
        if end == size:
            return None, (num, ts, clen, dlen)
        n = min(4, size - end)
        if self._read(end, n) == _SYNC_BYTES[:n]:
            return None, (num, ts, clen, dlen)
        if depth < _MAX_CHAIN and self._check(end, depth + 1)[0] is None:
            return None, (num, ts, clen, dlen)
        return "lengths do not lead to the next event", None

    def __iter__(self):
        return self

    def __next__(self):
        while self.pos < self.size:
            at = self.pos
            why, h = self._check(at)
            if why is None:
                num, ts, clen, dlen = h
                c0 = at + _HEADER.size
                body = self._read(c0, clen + dlen)
                ev = Event(num, ts, body[:clen].decode("latin-1"), body[clen:], at)
                self.pos = c0 + clen + dlen
                self.events += 1
                return ev
            nxt = self._find(_SYNC_BYTES, at + 1)
            while nxt >= 0 and self._check(nxt)[0] is not None:
                nxt = self._find(_SYNC_BYTES, nxt + 1)
            nxt = self.size if nxt < 0 else nxt
            self.damage.append(Damage(at, nxt - at, why))
            self.pos = nxt
        raise StopIteration


@dataclass
class Log:
    path: str
    events: list = field(default_factory=list)
    size: int = 0
    damage: list = field(default_factory=list)  # Damage regions, in file order

    @property
    def damage_offset(self):
        """Byte offset of the first damaged region, -1 if none."""
        return self.damage[0].offset if self.damage else -1

    @property
    def skipped_bytes(self):
        return sum(d.skipped for d in self.damage)

    def channel(self, name):
        return [e for e in self.events if e.channel == name]


def _progress(path, progress):
    return progress and sys.stderr.isatty()


def read(path, progress=False, channels=None):
    """Every readable event (only those on `channels` when given), with the damage skipped."""
    log = Log(str(path))
    show = _progress(path, progress)
    last = -1
    with Reader(path) as r:
        log.size = r.size
        for ev in r:
            if channels is None or ev.channel in channels:
                log.events.append(ev)
            if show and r.size:
                pct = 100 * r.pos // r.size
                if pct // 10 != last // 10:
                    print(f"\rreading {path}: {pct}%", end="", file=sys.stderr, flush=True)
                    last = pct
        log.damage = list(r.damage)
    if show:
        print(file=sys.stderr)
    return log
