"""Summarizes a demo run: the simulator's final pose error (its JSON), the controller's
per-frame timing and deadline misses (PHOMO_STATUS in the LCM log), and the camera path
(PHOMO_POSE): its length, its largest deviation from the straight line from start to end,
and the area between them (the geodesic-area metric of Gans et al. 2003)."""
import json
import sys
from pathlib import Path

import numpy as np

from phomo_host import logio, types
from phomo_host.plot import camera_positions, geodesic_area

status_t = types.status_t


def main():
    log, sim_json = sys.argv[1], sys.argv[2]
    sim = json.loads(Path(sim_json).read_text())
    totals, misses, converged_at, modes, allocations, poses, over = [], 0, None, set(), 0, [], 0
    with logio.Reader(log) as reader:  # streamed; damage is skipped and counted
        events = [(ev.channel, types.decode(ev.data)) for ev in reader
                  if ev.channel in ("PHOMO_POSE", "PHOMO_STATUS")]
        damage = [d.as_dict() for d in reader.damage]
    for channel, m in events:
        if m is None:
            continue
        if channel == "PHOMO_POSE":
            poses.append(m)
            continue
        s = m
        if s.image_utime == 0:  # watchdog or shutdown: no frame
            continue
        totals.append(s.total_us)
        over += s.total_us > s.deadline_us
        misses = max(misses, s.deadline_misses)
        allocations = max(allocations, s.allocations)
        modes.add(int(s.mode))
        if s.mode == status_t.MODE_CONVERGED and converged_at is None:
            converged_at = int(s.iteration)
    t = np.array(totals) if totals else np.array([np.nan])
    path = camera_positions(poses) if poses else np.zeros((1, 3))
    line = path[-1] - path[0]
    u = line / max(np.linalg.norm(line), 1e-12)
    off = (path - path[0]) - np.outer((path - path[0]) @ u, u)
    out = {
        "converged": bool(sim.get("converged")) and converged_at is not None,
        "iterations": converged_at if converged_at is not None else int(sim["frames"]),
        # rounded to what they mean: 0.1 um, 1e-6 deg, 0.1 us
        "final_translation_error_m": round(sim["final_translation_error_m"], 7),
        "final_rotation_error_deg": round(sim["final_rotation_error_deg"], 6),
        "frame_us_p50": round(float(np.percentile(t, 50)), 1),
        "frame_us_p99": round(float(np.percentile(t, 99)), 1),
        "frame_us_max": round(float(np.max(t)), 1),
        "deadline_misses": int(misses),
        "frames_over_deadline": int(over),  # the same count from each frame's own timing
        "frames": len(totals),
        "modes_seen": [types.MODES.get(m, f"mode {m}") for m in sorted(modes)],
        "per_frame_allocations": int(allocations),  # counted by phomo-ctl in its per-frame path
        "path_length_m": round(float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))), 7),
        "path_straight_m": round(float(np.linalg.norm(line)), 7),
        "path_max_deviation_m": round(float(np.max(np.linalg.norm(off, axis=1))), 7),
        "path_area_m2": float(f"{geodesic_area(path):.4g}") if len(path) > 1 else 0.0,
        "log_damage": damage,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
