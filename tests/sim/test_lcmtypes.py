"""The message contract: bot_core types keep libbot's fingerprints (so existing camera
drivers interoperate), and phomo's types round-trip."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
sys.path.insert(0, str(BUILD / "python"))

import bot_core  # noqa: E402
import phomo  # noqa: E402


def test_bot_core_image_t_has_libbots_fingerprint():
    # libbot's generated bot_core/image_t.py carries this base hash (public generated code)
    text = (BUILD / "python" / "bot_core" / "image_t.py").read_text()
    assert "0x6fee6cb20472ff6a" in text
    assert bot_core.image_t._get_packed_fingerprint().hex() == "14739ffe13d5f5f0"
    assert bot_core.image_t.PIXEL_FORMAT_GRAY == 1497715271
    assert bot_core.image_t.PIXEL_FORMAT_LE_GRAY16 == 909199180


def test_round_trip():
    t = phomo.twist_t()
    t.utime, t.image_utime, t.image_seq, t.frame_id = 5, 4, 3, "camera"
    t.linear, t.angular, t.status = [0.1, -0.2, 0.3], [0.01, 0.02, -0.03], 0
    u = phomo.twist_t.decode(t.encode())
    assert (u.image_utime, u.frame_id, list(u.linear), u.status) == (4, "camera", [0.1, -0.2, 0.3], 0)
    img = bot_core.image_t()
    img.width, img.height, img.row_stride, img.pixelformat = 4, 2, 4, bot_core.image_t.PIXEL_FORMAT_GRAY
    img.data = bytes(range(8))
    img.size = 8
    img.nmetadata, img.metadata = 0, []
    back = bot_core.image_t.decode(img.encode())
    assert back.data == bytes(range(8)) and back.width == 4
