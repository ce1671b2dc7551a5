"""A position-based proportional controller on the simulator's ground truth, for testing
the LCM bridge: for every PHOMO_POSE it answers PHOMO_TWIST = gain * log(cMc*).
Usage: p_controller.py URL GAIN COUNT [FIXED]: answers COUNT poses, then stays silent;
FIXED ("vx,vy,vz,wx,wy,wz") answers with that twist instead of the law."""
import sys
import time

import lcm
import numpy as np

from phomo import pose_t, twist_t


def rot(tu):
    th = np.linalg.norm(tu)
    if th < 1e-12:
        return np.eye(3)
    k = tu / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def log_se3(R, t):
    c = np.clip((np.trace(R) - 1) / 2, -1, 1)
    th = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    w = w * (0.5 if th < 1e-9 else th / (2 * np.sin(th)))
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-9:
        V = np.eye(3) + 0.5 * W
    else:
        V = np.eye(3) + (1 - np.cos(th)) / th**2 * W + (th - np.sin(th)) / th**3 * W @ W
    return np.linalg.solve(V, t), w


def main():
    url, gain, count = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    fixed = [float(x) for x in sys.argv[4].split(",")] if len(sys.argv) > 4 else None
    instance = int(sys.argv[5]) if len(sys.argv) > 5 else 0x7E57
    lc = lcm.LCM(url)
    answered = [0]

    def on_pose(channel, data):
        p = pose_t.decode(data)
        R, t = rot(np.array(p.cMo_tu)), np.array(p.cMo_t)
        Rd, td = rot(np.array(p.desired_cMo_tu)), np.array(p.desired_cMo_t)
        # desired camera frame in the current one: cMc* = cMo (c*Mo)^-1
        Rcd = R @ Rd.T
        tcd = t - Rcd @ td
        v, w = log_se3(Rcd, tcd)
        msg = twist_t()
        msg.utime = p.utime
        msg.image_utime = p.utime
        msg.image_seq = p.seq
        msg.frame_id = "camera"
        msg.linear = list(gain * v) if fixed is None else fixed[:3]
        msg.angular = list(gain * w) if fixed is None else fixed[3:]
        msg.status = 0
        msg.instance, msg.seq = instance, answered[0]
        lc.publish("PHOMO_TWIST", msg.encode())
        answered[0] += 1

    lc.subscribe("PHOMO_POSE", on_pose)
    print("listening on PHOMO_POSE", file=sys.stderr, flush=True)  # the tests wait for this line
    while answered[0] < count:
        lc.handle_timeout(10000)
    time.sleep(3600)  # silent, subscribed to nothing more: killed by the test


if __name__ == "__main__":
    main()
