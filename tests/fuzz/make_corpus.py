"""Seeds for the fuzzer: valid GRAY, RGB and 16-bit images of the fuzz camera's size,
and a few broken ones."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, sys.argv[2])
from bot_core import image_t  # noqa: E402

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
W, H = 64, 48
v, u = np.mgrid[0:H, 0:W]
g = (128 + 100 * np.sin(0.3 * (u + 2)) * np.cos(0.2 * v)).astype(np.uint8)
for name, fmt, data, stride in [("gray", image_t.PIXEL_FORMAT_GRAY, g.tobytes(), W),
                                ("rgb", image_t.PIXEL_FORMAT_RGB, np.repeat(g[..., None], 3, 2).tobytes(), 3 * W),
                                ("le16", image_t.PIXEL_FORMAT_LE_GRAY16, (g.astype("<u2") * 257).tobytes(), 2 * W)]:
    m = image_t()
    m.utime, m.width, m.height, m.row_stride, m.pixelformat = 1, W, H, stride, fmt
    m.data, m.size, m.nmetadata, m.metadata = data, len(data), 0, []
    b = m.encode()
    (out / f"{name}.bin").write_bytes(b)
    (out / f"{name}_truncated.bin").write_bytes(b[: len(b) // 3])


# seed logs for fuzz_log: a few events on phomo's channels, one torn at the end
if len(sys.argv) > 3:
    import lcm
    logs = Path(sys.argv[3])
    logs.mkdir(parents=True, exist_ok=True)
    path = logs / "small.lcmlog"
    f = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(4):
        f.write_event(1000 * k, "PHOMO_IMAGE" if k % 2 == 0 else "PHOMO_TWIST", (out / "gray.bin").read_bytes()[: 200 + k])
    f.close()
    data = path.read_bytes()
    (logs / "torn.lcmlog").write_bytes(data[:-7])
