"""The procedural built-in assets presets bake when no input mesh is given (a preset's
``[asset]`` table): planes, a bump, a sawn log end, cylinders and cups, an icosphere.
Sizes are in mesh units (the paper's figures use unit sizes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baker.pipeline.load import LoadedMesh, load_mesh_arrays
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

    kind: str = "plane"
    size: float = 1.0
    cells: int = 40
    radius: float = 0.5
    height: float = 1.0
    around: int = 48
    up: int = 32
    subdivisions: int = 4
    bump_height: float = 0.25
    bump_width: float = 0.15
    jitter: float = 0.25

    def __post_init__(self):
        def need(ok, name, what):
            if not ok:
                raise ValueError(f"AssetSpec.{name}: expected {what}, got {getattr(self, name)!r}")

        need(self.kind in ASSET_KINDS, "kind", f"one of {list(ASSET_KINDS)}")
        for k in ("size", "radius", "height", "bump_width"):
            need(math.isfinite(getattr(self, k)) and getattr(self, k) > 0, k, "a finite value > 0")
        need(math.isfinite(self.bump_height), "bump_height", "a finite value")
        need(1 <= self.cells <= 1000, "cells", "an integer in [1, 1000]")
        need(3 <= self.around <= 2000, "around", "an integer in [3, 2000]")
        need(1 <= self.up <= 2000, "up", "an integer in [1, 2000]")
        need(0 <= self.subdivisions <= 7, "subdivisions", "an integer in [0, 7]")
        need(0 <= self.jitter < 0.5, "jitter", "a value in [0, 0.5)")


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
