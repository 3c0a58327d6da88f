"""Regenerate the images that ship with presets (developer script).

    python tools/make_preset_images.py [--out DIR]     # default: the presets/ folder

``presets/image-stress.png``: the word CRACK in black on white (Fig. 9), drawn from a 5×7
bitmap font so that no font file is needed.  Black = full stress (§4.2.4).
``presets/image-stress-region.png``: the same letters grown by one bit — the letters'
region, which the second pass leaves unstressed (inverted: "decreasing the stress in the
letter region and reinitializing the surrounding area"), so that the narrow gaps inside
and between the letters do not crack and the word stays legible.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.formats.images import write_png8  # noqa: E402

GLYPHS = {
    "C": [" ### ", "#   #", "#    ", "#    ", "#    ", "#   #", " ### "],
    "R": ["#### ", "#   #", "#   #", "#### ", "# #  ", "#  # ", "#   #"],
    "A": [" ### ", "#   #", "#   #", "#####", "#   #", "#   #", "#   #"],
    "K": ["#   #", "#  # ", "# #  ", "##   ", "# #  ", "#  # ", "#   #"],
}


def word_image(word: str = "CRACK", cell: int = 10, margin: int = 2, grow: int = 0) -> np.ndarray:
    """(H, W) float image: 1 white background, 0 black letters (grown by ``grow`` bits,
    8-neighbourhood)."""
    cols = len(word) * 6 - 1 + 2 * margin
    rows = 7 + 2 * margin
    bits = np.zeros((rows, cols), bool)
    for i, ch in enumerate(word):
        g = np.array([[c == "#" for c in row] for row in GLYPHS[ch]])
        bits[margin:margin + 7, margin + 6 * i:margin + 6 * i + 5] = g
    for _ in range(grow):
        b = bits.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                b |= np.roll(np.roll(bits, dy, axis=0), dx, axis=1)
        bits = b
    img = np.where(np.kron(bits, np.ones((cell, cell), bool)), 0.0, 1.0)
    side = max(img.shape)  # square, the word centred (the presets' plane is square)
    out = np.ones((side, side))
    y0 = (side - img.shape[0]) // 2
    out[y0:y0 + img.shape[0], :img.shape[1]] = img
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "presets"),
                    help="folder to write the images into")
    out = Path(ap.parse_args(argv).out)
    for name, grow in (("image-stress.png", 0), ("image-stress-region.png", 1)):
        img = word_image(grow=grow)
        write_png8(out / name, np.repeat(img[..., None], 3, axis=2), "sRGB")
        print(f"{out / name}: {img.shape[1]}x{img.shape[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
