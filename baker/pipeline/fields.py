"""Stress fields that need the output atlas, known only inside a bake.

:class:`AtlasBoundField` is the interface: a field whose simulation form depends on the
UVs of the output mesh L.  The bake calls :meth:`AtlasBoundField.bind_atlas` with the
corner UVs of L's faces (the parameter faces of the simulation mesh) and runs the field
it returns; an unbound one refuses to run.

:class:`ImageStress` — image-driven stress weights (Iben & O'Brien 2009, §4.2.4, Fig. 9):
"Given a gray-scale image, we use the color assigned to a triangle's center to determine
the amount of stress on that element […] the highest stress where there is black in the
input image and no stress where there is white."  The image is read by the baker
(:func:`baker.formats.images.read_grayscale`); the simulation only ever sees the per-face
weights (:class:`sim.fields.Masked`).

A new atlas-bound field subclasses :class:`AtlasBoundField` here (a field that needs no
atlas belongs in ``sim/fields``); presets name it in ``baker.app.preset_schema``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from baker.formats.images import read_grayscale
from sim.fields import Masked, StressField, UniformShrinkage, face_centroid_uv


class AtlasBoundField(StressField, ABC):
    """A stress field defined through the output atlas (see the module notes)."""

    @abstractmethod
    def bind_atlas(self, param_uv: np.ndarray) -> StressField:
        """The simulation field for parameter-face corner UVs ``param_uv`` (P, 3, 2)
        (glTF convention)."""

    def initial_stress(self, mesh, rng):
        raise RuntimeError(f"{type(self).__name__} needs the output atlas: bake it with "
                           "baker.pipeline.bake, which binds it (bind_atlas)")

    stress_rate = initial_stress
    separation_scale = initial_stress


def sample_bilinear(image: np.ndarray, uv: np.ndarray, wrap: bool = False) -> np.ndarray:
    """Sample an (H, W) image at texture coordinates ``uv`` (K, 2) → (K,).

    glTF convention: u to the right, v downward from the top-left corner (the image's
    first row); texel centres at (i + 0.5)/W; clamped to the edge texels (a stress image
    covers the atlas once, it does not tile) — or, with ``wrap``, repeated (a tile's
    image: texel W − 1 is next to texel 0).
    """
    h, w = image.shape
    if wrap:
        x = np.mod(uv[:, 0] * w - 0.5, w)
        y = np.mod(uv[:, 1] * h - 0.5, h)
        x0 = np.floor(x).astype(np.int64) % w
        y0 = np.floor(y).astype(np.int64) % h
        x1, y1 = (x0 + 1) % w, (y0 + 1) % h
        fx, fy = x - np.floor(x), y - np.floor(y)
        top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
        bot = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
        return top * (1 - fy) + bot * fy
    x = np.clip(uv[:, 0] * w - 0.5, 0.0, w - 1.0)
    y = np.clip(uv[:, 1] * h - 0.5, 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 1)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 1)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bot = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def face_weights(image: np.ndarray, centroid_uv: np.ndarray, wrap: bool = False) -> np.ndarray:
    """Per-face stress weights 1 − intensity at each face centre's UV (black = 1)."""
    return np.clip(1.0 - sample_bilinear(image, centroid_uv, wrap), 0.0, 1.0)


def image_tiles(image: np.ndarray, tolerance: float = 1.2) -> bool:
    """Whether a stress image repeats without a seam: on both axes the mean absolute step
    across its wrap (last column → first, last row → first) is at most ``tolerance`` ×
    the mean step between neighbouring columns / rows (the tiles' own seam check)."""
    img = np.asarray(image, np.float64)
    for a in (0, 1):
        wrap = np.abs(np.take(img, 0, axis=a) - np.take(img, -1, axis=a)).mean()
        if wrap > tolerance * np.abs(np.diff(img, axis=a)).mean() + 1e-6:
            return False
    return True


@dataclass(frozen=True)
class ImageStress(AtlasBoundField):
    """Uniform shrinkage weighted by a grayscale image through the output atlas (Fig. 9).

    Parameters
    ----------
    image : path of the image (black = full stress, white = none; ``invert`` swaps).
    initial, rate, jitter : as :class:`sim.fields.UniformShrinkage`.
    invert : weight 1 − (1 − intensity): stress where the image is white (Fig. 9's second
        pass: "reinitializing the surrounding area").

    The weights need the UVs of the output mesh L: the bake binds it
    (:meth:`bind_atlas`).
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

    def bind_atlas(self, param_uv: np.ndarray, wrap: bool = False) -> StressField:
        """The field for parameter-face corner UVs ``param_uv`` (P, 3, 2) (glTF convention);
        ``wrap``: the image repeats (a tile's UVs, which reach past [0, 1] across the wrap)."""
        img = read_grayscale(self.image)

        def weights(mesh) -> np.ndarray:
            w = face_weights(img, face_centroid_uv(mesh, param_uv), wrap)
            return 1.0 - w if self.invert else w

        return Masked(UniformShrinkage(self.initial, self.rate, self.jitter), weights)

    def tiles(self) -> bool:
        """Whether the image repeats without a seam (:func:`image_tiles`)."""
        return image_tiles(read_grayscale(self.image))
