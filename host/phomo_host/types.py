"""The message types generated from firmware/lcmtypes/*.lcm (lcm-gen writes them into the
build tree; PHOMO_BUILD points elsewhere), looked up by channel name or by fingerprint."""
import os
import sys
from pathlib import Path

# the types packaged with the tools (pip install ./host), else those of the build tree
# (an editable install: make setup; PHOMO_BUILD names another build tree)
_PACKAGED = Path(__file__).resolve().parent / "_lcmtypes"
_BUILD = Path(os.environ.get("PHOMO_BUILD", Path(__file__).resolve().parents[2] / "build"))
_TYPES_DIR = (_BUILD / "python" if "PHOMO_BUILD" in os.environ or (_BUILD / "python" / "phomo").is_dir() or
              not (_PACKAGED / "phomo").is_dir() else _PACKAGED)
if str(_TYPES_DIR) not in sys.path:
    sys.path.insert(0, str(_TYPES_DIR))

try:
    from bot_core import image_metadata_t, image_t  # noqa: E402,F401  (image_metadata_t: for log_cli)
    from phomo import config_t, pose_t, status_t, twist_t  # noqa: E402
except ImportError as e:  # pragma: no cover - a clear message instead of a traceback
    raise SystemExit(f"phomo-host: generated LCM types not found in {_TYPES_DIR} (run make, or pip install ./host): {e}")

TYPES = [image_t, twist_t, status_t, pose_t, config_t]
BY_FINGERPRINT = {t._get_packed_fingerprint(): t for t in TYPES}
MODES = {status_t.MODE_MOMENTS: "moments", status_t.MODE_LUMINANCE: "luminance", status_t.MODE_HOLD: "hold",
         status_t.MODE_STOPPED: "stopped", status_t.MODE_CONVERGED: "converged",
         status_t.MODE_HOMOGRAPHY: "homography", status_t.MODE_ACQUIRING: "acquiring"}
FAULTS = {getattr(status_t, n): n[len("FAULT_"):].lower() for n in dir(status_t) if n.startswith("FAULT_")}


# What status_t.error holds, by the controller's method (status_t.method) and its length: the
# moment kinds' visual features s - s*, or the homography's pose error (the camera centre in
# the taught camera frame over Z*, and theta-u of the rotation, rad; 4 DOF: the taught image
# centre's point over Z* and the angle about the optical axis; its 4th and 5th entries are 0).
FEATURE_NAMES = {4: ["xn", "yn", "an", "alpha"], 6: ["xn", "yn", "an", "rs_p1", "rs_p2", "alpha"]}
# kind patch: the taught patch's moment features (firmware/core/patch.hpp)
PATCH_NAMES = ["xn", "yn", "an", "tx", "ty", "alpha"]
HOMOGRAPHY_NAMES = {6: ["tx/Z*", "ty/Z*", "tz/Z*", "thetau_x", "thetau_y", "thetau_z"],
                    4: ["X/Z*", "Y/Z*", "Z/Z*", "(0) tilt x", "(0) tilt y", "-phi_z"]}


def error_labels(method, n, dof=None):
    """The names of the first n entries of status_t.error for this method (and dof)."""
    if method == "homography":
        names = HOMOGRAPHY_NAMES[4 if dof == 4 else 6]
    elif method == "patch":
        names = ["xn", "yn", "an", "alpha"] if n == 4 else PATCH_NAMES
    else:
        names = FEATURE_NAMES.get(n, [])
    return names[:n] if len(names) >= n else [str(i) for i in range(n)]


def error_title(method):
    """What status_t.error and status_t.ssd are, in words, for a figure or a screen."""
    if method == "homography":
        return ("pose error (t/Z*, theta-u in rad)", "alignment residual^2 (0-255 scale)")
    if method == "patch":
        return ("patch feature errors s - s* (alpha in rad)", "alignment residual^2 (0-255 scale)")
    return ("feature errors s - s* (alpha in rad)", "luminance SSD (0-255 scale)")


def instance_hex(i):
    """An instance id as phomo-ctl prints it: 16 hex digits of the unsigned 64-bit value."""
    return f"{int(i) & 0xFFFFFFFFFFFFFFFF:016x}"


def decode(data):
    """The decoded message, or None for an unknown type or bytes that do not decode."""
    t = BY_FINGERPRINT.get(bytes(data[:8]))
    if t is None:
        return None
    try:
        return t.decode(data)
    except Exception:
        return None
