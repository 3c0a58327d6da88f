"""The procedural built-in assets presets bake when no input mesh is given (a preset's
``[asset]`` table): planes, a bump, a sawn log end, cylinders and cups, an icosphere.
Sizes are in mesh units (the paper's figures use unit sizes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baker.pipeline.load import LoadedMesh, load_mesh_arrays
from baker.pipeline.params import check_params, param
from sim import primitives

ASSET_KINDS = ("plane", "cylinder", "cup", "sphere", "bump", "log")


@dataclass(frozen=True)
class AssetSpec:
    """The procedural default asset.

    kind : "plane" (square in z = 0), "bump" (plane with a Gaussian bump), "log" (a disk:
        a sawn log end), "cylinder"/"cup" (open tube around z from 0 to ``height``),
        "sphere" (icosphere).
    size : side of the plane/bump square.  radius : cylinder/sphere radius, log disk
        radius.  height : cylinder height.  subdivisions : icosphere subdivisions.
    bump_height, bump_width : Gaussian bump amplitude and σ (mesh units).
    edge : edge length of the curved kinds' meshes (bump, cylinder, cup; mesh units).

    No built-in asset prefers a direction (a grid's rows and columns show through the
    cracks, docs/simulation.md): the flat kinds are as few triangles as their outline
    needs — the plane two, the log a 64-sided fan — and the simulation mesh is made by
    the bake (:mod:`sim.isomesh`); the curved kinds are isotropic meshes finer than the
    presets' simulation meshes (``edge``), simplified into the output mesh, onto which the
    simulation mesh is lifted back, so the simulation sees a smooth surface.
    """

    kind: str = param("plane", choices=ASSET_KINDS)
    size: float = param(1.0, gt=0)
    radius: float = param(0.5, gt=0)
    height: float = param(1.0, gt=0)
    subdivisions: int = param(4, ge=0, le=7)
    bump_height: float = param(0.25, finite=True)
    bump_width: float = param(0.15, gt=0)
    edge: float = param(0.008, gt=0)

    def __post_init__(self):
        check_params(self)


LOG_SIDES = 64  #: the log's outline: a polygon this fine looks round at 1024² and up


def build_asset(spec: AssetSpec, name: str) -> LoadedMesh:
    """The asset ``spec`` describes, as a repaired :class:`~baker.pipeline.load.LoadedMesh`
    called ``name``."""
    a = spec
    if a.kind == "plane":
        h = 0.5 * a.size
        pos = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        faces = np.array([[0, 1, 2], [0, 2, 3]])
    elif a.kind == "bump":
        pos, faces = primitives.isotropic_plane(a.edge, a.size)
        r2 = (pos[:, 0] ** 2 + pos[:, 1] ** 2) / (2 * a.bump_width ** 2)
        pos[:, 2] = a.bump_height * np.exp(-r2)
    elif a.kind == "log":
        t = np.linspace(0.0, 2.0 * np.pi, LOG_SIDES, endpoint=False)
        pos = np.vstack([[0.0, 0.0, 0.0],
                         np.column_stack([a.radius * np.cos(t), a.radius * np.sin(t),
                                          np.zeros(LOG_SIDES)])])
        i = np.arange(LOG_SIDES)
        faces = np.column_stack([np.zeros(LOG_SIDES, np.int64), 1 + i, 1 + (i + 1) % LOG_SIDES])
    elif a.kind in ("cylinder", "cup"):
        pos, faces = primitives.isotropic_cylinder(a.edge, a.radius, a.height)
    else:  # sphere
        pos, faces = primitives.icosphere(a.subdivisions, a.radius)
    return load_mesh_arrays(pos, faces, name=name)
