"""Heuristic stress fields (Iben & O'Brien 2009, §3.2 and §4.2).

A field contributes an initial stress and/or a stress rate, per face, in each face's
own frame (packed σ11, σ22, σ12), and/or a separation-tensor scale.  See
:class:`sim.fields.base.StressField`.

* :class:`UniformShrinkage` — ``c δ`` (§4.2; glaze and mud, Figs. 1, 5, 6).
* :class:`Directional` — ``v vᵀ`` along one direction (§4.2.1, Eq. 10; wood, Fig. 7).
* :class:`Rings` — along circles around an axis (§4.2.1; sawn log end, Fig. 8).
* :class:`Impact` — radial + concentric (§4.2.2, Eqs. 11–13; glass, Fig. 3).
* :class:`CurvatureBias`, :class:`CurvatureScale` — curvature (§4.2.3, Figs. 2, 4, 15).
* :class:`Masked` — per-face weights, e.g. from an image (§4.2.4, Fig. 9).
* :class:`Noisy` — correlated material noise (§4.2).
"""

from .base import StressField, packed_isotropic
from .curvature import CurvatureBias, CurvatureScale, curvature_measure
from .directional import Directional, packed_outer, perp, to_face_frame
from .impact import Impact, impact_weight
from .modifiers import FourierNoise, Masked, Noisy, face_centroid_uv, rotate_packed
from .rings import Rings, hoop_directions
from .uniform import UniformShrinkage

__all__ = [
    "CurvatureBias", "CurvatureScale", "Directional", "FourierNoise", "Impact", "Masked",
    "Noisy", "Rings", "StressField", "UniformShrinkage", "curvature_measure",
    "face_centroid_uv", "hoop_directions", "impact_weight", "packed_isotropic",
    "packed_outer", "perp", "rotate_packed", "to_face_frame",
]
