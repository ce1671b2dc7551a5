"""Runs processes that talk LCM inside a private network namespace with only loopback
(multicast routed to lo), so no datagram can leave the machine (DESIGN.md). Needs root;
without it the processes run on the host with LCM's ttl=0 (packets stay on this host)."""
import os
import shutil
import subprocess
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
