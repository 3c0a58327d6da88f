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

    kind : "plane" (square in z = 0), "bump" (plane with a Gaussian bump), "log" (a disk
        cut from a plane: a sawn log end), "cylinder"/"cup" (open tube around z from 0 to
        ``height``), "sphere" (icosphere).
    size : side of the plane/bump/log square.  cells : grid cells per side.
    radius : cylinder/sphere radius, log disk radius.  height : cylinder height.
    around, up : cylinder cells.  subdivisions : icosphere subdivisions.
    bump_height, bump_width : Gaussian bump amplitude and σ (mesh units).
    jitter : vertex jitter of plane and cylinder grids (× cell size).
    """

    kind: str = param("plane", choices=ASSET_KINDS)
    size: float = param(1.0, gt=0)
    cells: int = param(40, ge=1, le=1000)
    radius: float = param(0.5, gt=0)
    height: float = param(1.0, gt=0)
    around: int = param(48, ge=3, le=2000)
    up: int = param(32, ge=1, le=2000)
    subdivisions: int = param(4, ge=0, le=7)
    bump_height: float = param(0.25, finite=True)
    bump_width: float = param(0.15, gt=0)
    jitter: float = param(0.25, ge=0, lt=0.5)

    def __post_init__(self):
        check_params(self)


def build_asset(spec: AssetSpec, name: str) -> LoadedMesh:
    """The asset ``spec`` describes, as a repaired :class:`~baker.pipeline.load.LoadedMesh`
    called ``name``."""
    a = spec
    if a.kind in ("plane", "bump", "log"):
        pos, faces = primitives.plane(a.cells, a.size, a.jitter, rng=0)
        if a.kind == "bump":
            r2 = (pos[:, 0] ** 2 + pos[:, 1] ** 2) / (2 * a.bump_width ** 2)
            pos[:, 2] = a.bump_height * np.exp(-r2)
        elif a.kind == "log":
            c = pos[faces].mean(axis=1)
            r = min(a.radius, 0.5 * a.size)
            keep = np.hypot(c[:, 0], c[:, 1]) <= r
            used, faces = np.unique(faces[keep], return_inverse=True)
            pos, faces = pos[used], faces.reshape(-1, 3)
    elif a.kind in ("cylinder", "cup"):
        pos, faces = primitives.cylinder(a.around, a.up, a.radius, a.height, a.jitter, rng=0)
    else:  # sphere
        pos, faces = primitives.icosphere(a.subdivisions, a.radius)
    return load_mesh_arrays(pos, faces, name=name)
