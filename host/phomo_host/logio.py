"""Reading LCM logs with lcm's own reader: every event up to the end or to the first
damage (a truncated or corrupt event), whose byte offset is reported; nothing before it
is lost."""
import sys
from dataclasses import dataclass, field

import lcm


@dataclass
class Event:
    eventnum: int
    timestamp: int  # us
    channel: str
    data: bytes


@dataclass
class Log:
    path: str
    events: list = field(default_factory=list)
    size: int = 0
    damage_offset: int = -1  # byte offset of the first unreadable event, -1 if none
    damage: str = ""

    def channel(self, name):
        return [e for e in self.events if e.channel == name]


def read(path, progress=False):
    log = Log(path)
    f = lcm.EventLog(path, "r")
    log.size = f.size()
    last_report = -1
    while True:
        offset = f.tell()
        try:
            ev = f.read_next_event()
        except Exception as e:  # lcm raises on a damaged event
            log.damage_offset, log.damage = offset, str(e) or type(e).__name__
            break
        if ev is None:
            if offset < log.size:  # bytes left that are not a whole event: torn at the end
                log.damage_offset, log.damage = offset, f"truncated event ({log.size - offset} bytes left)"
            break
        log.events.append(Event(ev.eventnum, ev.timestamp, ev.channel, ev.data))
        if progress and log.size:
            pct = int(100 * f.tell() / log.size)
            if pct // 10 != last_report // 10:
                print(f"\rreading {path}: {pct}%", end="", file=sys.stderr, flush=True)
                last_report = pct
    if progress:
        print(file=sys.stderr)
    f.close()
    return log
