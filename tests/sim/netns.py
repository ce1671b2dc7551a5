"""Runs processes that talk LCM inside a private network namespace with only loopback
(multicast routed to lo), so no datagram can leave the machine (DESIGN.md). Needs root;
without it the processes run on the host with LCM's ttl=0 (packets stay on this host)."""
import os
import shutil
import subprocess
import time
import uuid
from contextlib import contextmanager


def can_use_netns():
    return os.geteuid() == 0 and shutil.which("ip") is not None


@contextmanager
def private_network():
    """Yields a prefix to put before a command ([] when running on the host)."""
    if not can_use_netns():
        print("netns: not root, running on the host with ttl=0")
        yield []
        return
    ns = "phomo-" + uuid.uuid4().hex[:8]
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        for cmd in (["link", "set", "lo", "up"], ["link", "set", "lo", "multicast", "on"],
                    ["route", "add", "224.0.0.0/4", "dev", "lo"]):
            subprocess.run(["ip", "-n", ns, *cmd], check=True)
        yield ["ip", "netns", "exec", ns]
    finally:
        subprocess.run(["ip", "netns", "del", ns], check=False)


def wait_for_stderr(proc, text, timeout=120.0):
    """Reads proc's stderr (a text pipe) line by line until a line holds text: an event, not a
    fixed time, so a loaded machine only makes the wait longer. Returns the lines read (the
    caller keeps them: they are no longer in the pipe). Stops early when the process exits
    (the lines say why); kills it after timeout seconds without the line."""
    import threading
    timer = threading.Timer(timeout, proc.kill)
    timer.start()
    lines = []
    try:
        for line in iter(proc.stderr.readline, ""):
            lines.append(line)
            if text in line:
                break
    finally:
        timer.cancel()
    return "".join(lines)


def wait_for_log(prefix, url, log, channel="PHOMO_LOGGER_PROBE", timeout=120.0):
    """Publishes a probe message inside the namespace until lcm-logger has written it to log:
    the logger is then listening (instead of sleeping and hoping it is)."""
    import sys
    import time
    code = ("import lcm, sys; lc = lcm.LCM(sys.argv[1]); lc.publish(sys.argv[2], b'probe')")
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        subprocess.run([*prefix, sys.executable, "-c", code, url, channel], check=True, capture_output=True)
        if os.path.exists(log) and os.path.getsize(log) > 0:
            return
        time.sleep(0.05)  # a poll period, not a guess at readiness
    raise TimeoutError(f"lcm-logger wrote nothing to {log} in {timeout} s")


def wait_for_logged(log, done, timeout=120.0):
    """Returns once done(events) holds for the events lcm-logger has written to log so far
    (a list of (channel, data)): what the test needs is on disk (an event, not a time).
    A tail being written is not an event yet."""
    import time
    import lcm
    end = time.monotonic() + timeout
    while True:
        events = []
        try:
            for ev in lcm.EventLog(str(log), "r"):
                events.append((ev.channel, ev.data))
        except (IOError, OSError, ValueError):
            pass  # a torn tail: the events before it count
        if done(events):
            return events
        if time.monotonic() > end:
            raise TimeoutError(f"{log}: what the test waits for was not logged in {timeout} s")
        time.sleep(0.05)  # a poll period


def wait_for_message(prefix, url, channel, timeout=120.0):
    """Returns once a message on channel was heard inside the namespace: a publisher is
    running (an event, not a fixed time)."""
    import sys
    code = ("import lcm, sys\n"
            "lc = lcm.LCM(sys.argv[1]); seen = []\n"
            "lc.subscribe(sys.argv[2], lambda c, d: seen.append(1))\n"
            "while not seen: lc.handle_timeout(100)\n")
    subprocess.run([*prefix, sys.executable, "-c", code, url, channel], check=True, capture_output=True,
                   timeout=timeout)


def finish(proc, input=None, timeout=60.0):
    """Popen.communicate() for a process whose pipes have already been read with readline
    (wait_for_stderr, a JSON line loop): communicate() reads the pipes' file descriptors when
    more than one is open, so whatever the text wrappers had buffered past the last line read
    (a line and a part of the next, on a busy machine) is lost and the output starts mid-line.
    Reads the rest through the wrappers instead (their buffers first), both pipes at once so
    neither can fill; kills the process after timeout seconds (subprocess.TimeoutExpired)."""
    import threading
    if input is not None:
        proc.stdin.write(input)
    if proc.stdin is not None:
        proc.stdin.close()
    got = {}

    def drain(name):
        f = getattr(proc, name)
        got[name] = f.read() if f is not None else None

    readers = [threading.Thread(target=drain, args=(n,), daemon=True) for n in ("stdout", "stderr")]
    for t in readers:
        t.start()
    deadline = time.monotonic() + timeout
    for t in readers:
        t.join(max(0.0, deadline - time.monotonic()))
    if any(t.is_alive() for t in readers):
        proc.kill()
        for t in readers:
            t.join()
        proc.wait()
        raise subprocess.TimeoutExpired(proc.args, timeout)
    proc.wait(max(0.0, deadline - time.monotonic()) + 1.0)
    return got["stdout"], got["stderr"]
