"""Heuristic stress fields (Iben & O'Brien 2009, §3.2 and §4.2).

A field contributes an initial stress and/or a stress rate, per face, in each face's
own frame (packed σ11, σ22, σ12).  See :class:`sim.fields.base.StressField`.
"""

from .base import StressField, packed_isotropic
from .uniform import UniformShrinkage

__all__ = ["StressField", "UniformShrinkage", "packed_isotropic"]
