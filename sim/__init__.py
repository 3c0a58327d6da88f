"""crackbake's crack simulation: Iben & O'Brien, "Generating surface crack patterns",
Graphical Models 71(6), 2009.

No file formats and no rendering here: arrays in, arrays out.

>>> from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate
>>> pos, faces = primitives.plane(40)
>>> result = simulate(CrackMesh(pos, faces), SimParams(), [UniformShrinkage(1.0)], seed=1)

Modules: :mod:`sim.mesh` (the cracking mesh), :mod:`sim.geometry` (frames, β),
:mod:`sim.relax` (Eqs. 1, 4–9), :mod:`sim.separation` (Eq. 3), :mod:`sim.crack` (§4.3),
:mod:`sim.simulate` (the loop, §3.1), :mod:`sim.fields` (§4.2), :mod:`sim.curvature`,
:mod:`sim.boundary` (fixed-boundary selectors), :mod:`sim.finish` and :mod:`sim.post`
(§5), :mod:`sim.timelapse` (Fig. 14), :mod:`sim.network` (statistics of a crack network:
orientation moments, tortuosity, junction angles — the claims as numbers),
:mod:`sim.isomesh` (isotropic simulation meshes conforming to a parameter mesh),
:mod:`sim.constraints` (bonded layers, symmetric and held boundaries: projectors of the
virtual displacement), :mod:`sim.periodic` (the flat-torus domain of tileable materials:
its mesh, the minimum image, the periodic crack graph), :mod:`sim.active` (local
relaxation on an active set of nodes, ``SimParams.active_tol``), :mod:`sim.chebyshev`
(RKC integration of the relaxation, ``SimParams.integrator``), :mod:`sim.chunks` (fixed
face chunks: the global kernels on every core, identical on any number).
"""

from . import boundary, periodic, post, primitives
from .crack import CrackPolicy
from .fields import (CurvatureBias, CurvatureScale, Directional, Impact, Masked, Noisy, Rings,
                     StressField, UniformShrinkage)
from .finish import finish_cracks
from .invariants import validate
from .mesh import CRACK, FIXED, FREE, CrackMesh, SimResult
from .simulate import CrackEvent, SimParams, Simulation, simulate
from .timelapse import Frame, frames

__all__ = [
    "CRACK", "FIXED", "FREE", "CrackEvent", "CrackMesh", "CrackPolicy", "CurvatureBias",
    "CurvatureScale", "Directional", "Frame", "Impact", "Masked", "Noisy", "Rings",
    "SimParams", "SimResult", "Simulation", "StressField", "UniformShrinkage", "boundary",
    "finish_cracks", "frames", "periodic", "post", "primitives", "simulate", "validate",
]
