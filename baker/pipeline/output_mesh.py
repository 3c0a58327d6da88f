"""The output mesh L and its atlas: simplify (or keep the input) → unwrap (or keep its
UVs) → tangent frames.

Simplification comes before the unwrap because fast-simplification knows only points and
triangles and would break UV seams (docs/conventions.md, "pipeline order").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .load import LoadedMesh
from .settings import BakeSettings
from .repair import repair
from .simplify import cluster, simplify
from .tangents import TangentFrames, tangent_frames
from .unwrap import unwrap


STALL = 1.5  #: simplification stalled when it leaves more than this × the target faces
LOW_DENSITY = 0.25  #: warn below this fraction of the ideal texel density (module docstring)


def _repaired(pos: np.ndarray, fcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge collapses and clustering can join sheets along an edge (non-manifold) or flip
    a face: L gets the loader's repairs too."""
    fixed = repair(pos, fcs)
    return fixed.positions, fixed.faces


def atlas_density(positions: np.ndarray, faces: np.ndarray, texels_per_unit: float,
                  resolution: int) -> float:
    """The atlas's texel density over the ideal one: ``texels_per_unit`` ÷ the density at
    which the surface area would fill the resolution² page exactly (√(R² / area));
    scale-free (1 = a perfect packing, ~0.7 typical for xatlas)."""
    p = positions[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    return float(texels_per_unit / (resolution / np.sqrt(area))) if area > 0 else 1.0


@dataclass(frozen=True)
class OutputMesh:
    """L with its atlas: ``positions`` (n, 3) and ``faces`` (m, 3) of the welded mesh the
    simulation mesh conforms to; ``atlas_faces`` (m, 3) into atlas vertices with ``uv`` (k, 2)
    (glTF convention) and ``vmapping`` (k,) atlas vertex → L vertex; ``frames`` per atlas
    vertex."""

    positions: np.ndarray
    faces: np.ndarray
    atlas_faces: np.ndarray
    uv: np.ndarray
    vmapping: np.ndarray
    frames: TangentFrames


def output_mesh(mesh: LoadedMesh, settings: BakeSettings, timings: dict[str, float],
                warnings: list[str]) -> tuple[OutputMesh, bool]:
    """L (simplified or kept) with its atlas; returns (L, simplified?).  Adds ``simplify``
    and ``unwrap`` seconds to ``timings``; problems that do not stop the bake are appended
    to ``warnings``."""
    t = time.perf_counter()
    if settings.keep_uvs:
        if mesh.uv is None:
            raise ValueError(f"{mesh.source}: keep_uvs needs a mesh with UVs; this one has none")
        pos, fcs, uv = mesh.positions, mesh.faces, mesh.uv
        # the simulation needs the welded surface: UV-split vertices joined (the loader's
        # surface vertices: sheets cut apart at non-manifold edges stay apart)
        wpos, wfaces = mesh.surface()
        weld = mesh.surface_vertex if mesh.surface_vertex is not None else \
            np.arange(pos.shape[0])
        timings["unwrap"] = 0.0
        frames = tangent_frames(pos, fcs, uv, group=weld)
        return OutputMesh(wpos, wfaces, fcs, uv, weld, frames), False
    pos, fcs = mesh.surface()  # the welded surface (same faces, same order): a new atlas
    simplified = False
    if settings.output_faces is not None and fcs.shape[0] > settings.output_faces:
        target = settings.output_faces
        pos, fcs = _repaired(*simplify(pos, fcs, target_faces=target))
        if fcs.shape[0] > STALL * target:  # collapses stalled (slivers): cluster instead
            got = fcs.shape[0]
            cpos, cfcs = _repaired(*cluster(*mesh.surface(), target))
            if cfcs.shape[0] > target:
                cpos, cfcs = _repaired(*simplify(cpos, cfcs, target_faces=target))
            if 0 < cfcs.shape[0] < got:
                warnings.append(f"{mesh.source or mesh.name}: simplification stalled at "
                                f"{got} faces (target {target}; slivers); the output mesh "
                                f"was made by vertex clustering ({cfcs.shape[0]} faces)")
                pos, fcs = cpos, cfcs
        simplified = True
    timings["simplify"] = time.perf_counter() - t
    t = time.perf_counter()
    want_pad = max(2, settings.padding // 2)
    atlas = unwrap(pos, fcs, resolution=settings.resolution, padding_px=want_pad,
                   timeout_s=settings.unwrap_timeout_s)
    timings["unwrap"] = time.perf_counter() - t
    label = mesh.source or mesh.name
    if atlas.padding_px < want_pad:
        warnings.append(f"{label}: the UV charts fit the {settings.resolution}² atlas only "
                        f"with {atlas.padding_px} px between charts instead of {want_pad}; "
                        f"maps may bleed at lower mip levels")
    density = atlas_density(pos, fcs, atlas.texels_per_unit, settings.resolution)
    if density < LOW_DENSITY:
        warnings.append(f"{label}: low texel density: the UV charts cover the surface at "
                        f"{density:.0%} of the linear density one {settings.resolution}² "
                        f"atlas could give (many small charts); raise the resolution or "
                        f"lower output_faces")
    if atlas.overlapping_faces:
        # xatlas could not separate every chart: those faces share texels in every map
        warnings.append(f"{label}: {atlas.overlapping_faces} faces overlap "
                        f"in the UV atlas; their maps are shared")
    apos = pos[atlas.vmapping]
    normals = None
    if simplified:
        # L shades like the input: its vertex normals are the input's smooth normals
        # there, so the normal map holds only what L's shape lacks (docs/baker.md)
        from .lift import shading_normals
        normals = shading_normals(pos, mesh.positions, mesh.faces)[atlas.vmapping]
    frames = tangent_frames(apos, atlas.faces, atlas.uv, group=atlas.vmapping, normals=normals)
    return OutputMesh(pos, fcs, atlas.faces, atlas.uv, atlas.vmapping, frames), simplified
