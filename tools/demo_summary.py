"""Summarizes a demo run: the simulator's final pose error (its JSON) and the controller's
per-frame timing and deadline misses (PHOMO_STATUS in the LCM log)."""
import json
import sys
from pathlib import Path

import lcm
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "build" / "python"))
from phomo import status_t  # noqa: E402


def main():
    log, sim_json = sys.argv[1], sys.argv[2]
    sim = json.loads(Path(sim_json).read_text())
    totals, misses, converged_at, modes, allocations = [], 0, None, set(), 0
    for ev in lcm.EventLog(log, "r"):
        if ev.channel != "PHOMO_STATUS":
            continue
        s = status_t.decode(ev.data)
        if s.image_utime == 0:  # watchdog or shutdown: no frame
            continue
        totals.append(s.total_us)
        misses = max(misses, s.deadline_misses)
        allocations = max(allocations, s.allocations)
        modes.add(int(s.mode))
        if s.mode == status_t.MODE_CONVERGED and converged_at is None:
            converged_at = int(s.iteration)
    t = np.array(totals) if totals else np.array([np.nan])
    out = {
        "converged": bool(sim.get("converged")) and converged_at is not None,
        "iterations": converged_at if converged_at is not None else int(sim["frames"]),
        "final_translation_error_m": sim["final_translation_error_m"],
        "final_rotation_error_deg": sim["final_rotation_error_deg"],
        "frame_us_p50": float(np.percentile(t, 50)),
        "frame_us_p99": float(np.percentile(t, 99)),
        "frame_us_max": float(np.max(t)),
        "deadline_misses": int(misses),
        "frames": len(totals),
        "modes_seen": sorted(modes),
        "per_frame_allocations": int(allocations),  # counted by phomo-ctl in its per-frame path
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
