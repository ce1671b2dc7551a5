"""Writes the natural dense textures the simulator offers (target.generator: gravel,
grass, brick, astronaut, coffee, rocket) into DIR, with a LICENSE.txt naming their sources: scikit-image's
sample photographs (512 x 512) in gray, as they are. (They were once mirrored 2 x 2 to
tile without seams; the mirror point then sat at the centre of the view of a camera above
the target's centre and made the view symmetric, which hides translation from weighted
moments. A target maps its texture once, so nothing needs the tiling.) The astronaut
portrait is a picture with structure at every scale, like the painting (Klimt) of the
thesis's dense-texture study. coffee and rocket are held out: no setting was chosen on
them (docs/results.md)."""
import sys
from pathlib import Path

import numpy as np
from skimage import data

SOURCES = {
    "gravel": "CC0Textures, Gravel04 (https://cc0textures.com/view.php?tex=Gravel04), CC0 1.0",
    "grass": "DeviantArt, linolafett, Grass 01 (https://www.deviantart.com/linolafett/art/Grass-01-434853879), CC0 1.0",
    "brick": "CC0Textures, Bricks25 (https://cc0textures.com/view.php?tex=Bricks25), CC0 1.0",
    "astronaut": "NASA Great Images, Eileen Collins (STS-93), public domain (no known copyright restrictions)",
    "coffee": "Pikolo Espresso Bar, coffee cup, by Rachel Michetti, CC0 1.0 (no copyright restrictions)",
    "rocket": "SpaceX, launch of DSCOVR on Falcon 9 (https://www.flickr.com/photos/spacexphotos/16511594820), "
              "public domain",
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
        write_pgm(out / f"{name}.pgm", img)
        lines.append(f"{name}.pgm: {source}; gray.")
    (out / "LICENSE.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
