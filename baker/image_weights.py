"""Image-driven stress weights (Iben & O'Brien 2009, §4.2.4, Fig. 9).

"Given a gray-scale image, we use the color assigned to a triangle's center to determine
the amount of stress on that element […] the highest stress where there is black in the
input image and no stress where there is white."  The image is read here, in the baker,
with OpenImageIO; the simulation only ever sees the per-face weights
(:class:`sim.fields.Masked`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.fields import Masked, StressField, UniformShrinkage, face_centroid_uv


def read_grayscale(path: str | Path) -> np.ndarray:
    """Read an image as (H, W) float32 intensity in [0, 1] (mean of its colour channels,
    alpha ignored).  Raises ValueError naming the file when it cannot be read."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise ValueError(f"{path}: cannot read the stress image: {buf.geterror()}")
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or px.size == 0:
        raise ValueError(f"{path}: the stress image has no pixels")
    px = np.asarray(px, np.float32)
    if px.ndim == 2:
        return np.clip(px, 0.0, 1.0)
    ch = px.shape[2]
    colour = px[:, :, : 3 if ch >= 3 else 1]
    return np.clip(colour.mean(axis=2), 0.0, 1.0)


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Sample an (H, W) image at texture coordinates ``uv`` (K, 2) → (K,).

    glTF convention: u to the right, v downward from the top-left corner (the image's
    first row); texel centres at (i + 0.5)/W; clamped to the edge texels (a stress image
    covers the atlas once, it does not tile).
    """
    h, w = image.shape
    x = np.clip(uv[:, 0] * w - 0.5, 0.0, w - 1.0)
    y = np.clip(uv[:, 1] * h - 0.5, 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 1)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 1)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bot = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def face_weights(image: np.ndarray, centroid_uv: np.ndarray) -> np.ndarray:
    """Per-face stress weights 1 − intensity at each face centre's UV (black = 1)."""
    return np.clip(1.0 - sample_bilinear(image, centroid_uv), 0.0, 1.0)


@dataclass(frozen=True)
class ImageStress(StressField):
    """Uniform shrinkage weighted by a grayscale image through the output atlas (Fig. 9).

    Parameters
    ----------
    image : path of the image (black = full stress, white = none; ``invert`` swaps).
    initial, rate, jitter : as :class:`sim.fields.UniformShrinkage`.
    invert : weight 1 − (1 − intensity): stress where the image is white (Fig. 9's second
        pass: "reinitializing the surrounding area").

    The weights need the UVs of the output mesh L, known only inside a bake:
    :meth:`bind_atlas` returns the simulation field for an atlas, and the baker calls it
    (an unbound ImageStress refuses to run).
    """

    image: str = ""
    initial: float = 1.0
    rate: float = 0.0
    jitter: float = 0.0
    invert: bool = False

    def __post_init__(self):
        if not self.image:
            raise ValueError("ImageStress.image: expected the path of a grayscale image")
        UniformShrinkage(self.initial, self.rate, self.jitter)  # validates the numbers

    def bind_atlas(self, param_uv: np.ndarray) -> StressField:
        """The field for parameter-face corner UVs ``param_uv`` (P, 3, 2) (glTF convention)."""
        img = read_grayscale(self.image)

        def weights(mesh) -> np.ndarray:
            w = face_weights(img, face_centroid_uv(mesh, param_uv))
            return 1.0 - w if self.invert else w

        return Masked(UniformShrinkage(self.initial, self.rate, self.jitter), weights)

    def initial_stress(self, mesh, rng):
        raise RuntimeError("ImageStress needs the output atlas: bake it with baker.bake.bake, "
                           "which binds it (ImageStress.bind_atlas)")
