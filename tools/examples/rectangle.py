"""Writes the thesis's symmetric test scene (2.4.4.1): a white 0.4 x 0.2 m rectangle on
black seen fronto-parallel from 1 m, as rect.pgm, with the camera file cam.yml (640x480,
45-degree vertical field of view, principal point at the centre)."""
import sys
from pathlib import Path

import numpy as np

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)
h, w = 480, 640
fy = fx = float((h / 2) / np.tan(np.radians(22.5)))
cx, cy = (w - 1) / 2, (h - 1) / 2
(out / "cam.yml").write_text(f"""%YAML:1.0
---
image_width: {w}
image_height: {h}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {fx!r}, 0., {cx!r}, 0., {fy!r}, {cy!r}, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
""")
v, u = np.mgrid[0:h, 0:w]
img = ((np.abs(u - cx) < 0.2 * fx) & (np.abs(v - cy) < 0.1 * fy)).astype(np.uint8) * 255
(out / "rect.pgm").write_bytes(b"P5\n%d %d\n255\n" % (w, h) + img.tobytes())
print(out / "rect.pgm")
