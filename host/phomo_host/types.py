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
         status_t.MODE_HOMOGRAPHY: "homography"}
FAULTS = {getattr(status_t, n): n[len("FAULT_"):].lower() for n in dir(status_t) if n.startswith("FAULT_")}


def decode(data):
    """The decoded message, or None for an unknown type or bytes that do not decode."""
    t = BY_FINGERPRINT.get(bytes(data[:8]))
    if t is None:
        return None
    try:
        return t.decode(data)
    except Exception:
        return None
