"""Writes the natural dense textures the simulator offers (target.generator: gravel,
grass, brick) into DIR: scikit-image's CC0 samples (512 x 512 gray), mirrored to
1024 x 1024 so they tile without seams, with a LICENSE.txt naming their sources."""
import sys
from pathlib import Path

import numpy as np
from skimage import data

SOURCES = {
    "gravel": "CC0Textures, Gravel04 (https://cc0textures.com/view.php?tex=Gravel04), CC0 1.0",
    "grass": "DeviantArt, linolafett, Grass 01 (https://www.deviantart.com/linolafett/art/Grass-01-434853879), CC0 1.0",
    "brick": "CC0Textures, Bricks25 (https://cc0textures.com/view.php?tex=Bricks25), CC0 1.0",
}


def write_pgm(path, img):
    path.write_bytes(b"P5\n%d %d\n255\n" % (img.shape[1], img.shape[0]) + np.ascontiguousarray(img).tobytes())


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    lines = ["Natural textures for phomo's simulator, from scikit-image's sample data",
             "(skimage.data; the notes of each loader give the source and licence):", ""]
    for name, source in SOURCES.items():
        img = getattr(data, name)()
        if img.ndim == 3:
            img = img.mean(axis=2).astype(np.uint8)
        tiled = np.block([[img, img[:, ::-1]], [img[::-1, :], img[::-1, ::-1]]])
        write_pgm(out / f"{name}.pgm", tiled)
        lines.append(f"{name}.pgm: {source}; mirrored 2 x 2 by phomo.")
    (out / "LICENSE.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
