"""crackbake's crack simulation: Iben & O'Brien, "Generating surface crack patterns",
Graphical Models 71(6), 2009.

No file formats and no rendering here: arrays in, arrays out.

>>> from sim import CrackMesh, SimParams, UniformShrinkage, simulate, primitives
>>> pos, faces = primitives.plane(40)
>>> result = simulate(CrackMesh(pos, faces), SimParams(), [UniformShrinkage(1.0)], seed=1)
"""

from .crack import CrackPolicy
from .fields import StressField, UniformShrinkage
from .invariants import validate
from .mesh import CRACK, FIXED, FREE, CrackMesh, SimResult
from .simulate import CrackEvent, SimParams, Simulation, simulate
from . import primitives

__all__ = [
    "CRACK", "FIXED", "FREE", "CrackEvent", "CrackMesh", "CrackPolicy", "SimParams",
    "SimResult", "Simulation", "StressField", "UniformShrinkage", "primitives", "simulate",
    "validate",
]
