"""What a bake is asked to do: :class:`BakeSettings` (sizes, modes, the map formats) and
the simulation :class:`Pass` es (Iben & O'Brien 2009, §3.1; several passes on one cracked
mesh as in Fig. 9)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sim import SimParams, StressField

from .pad import padding_for
from .params import check_params, param


@dataclass(frozen=True)
class BakeSettings:
    """What to bake and how (geometry sizes are relative to S's mean edge length h).

    Attributes
    ----------
    resolution : texture size in texels (square).
    supersample : 1, 2 or 4 samples per texel side (anti-aliasing).
    output_faces : simplification target for L (faces), or None to keep the input mesh.
    keep_uvs : keep the input's own UVs (and mesh) as L instead of unwrapping.
    preset_colors : use the preset's colours (and roughness, metallic) everywhere instead
        of the input's own material (transferred into the new atlas, or, with
        ``keep_uvs``, its base-colour texture kept).
    sim_triangles : target triangle count of the simulation mesh S.
    normal_convention : "opengl" (+Y, default) or "directx" (−Y).
    data_format : "png16" (16-bit PNG, normalised, range recorded) or "exr" (32-bit float,
        mesh units) for depth, height and curl.
    mask_mode : "gaps" (widened cracks with side walls) or "lines" (thin lines, glaze).
    line_width_px : crack line width for ``mask_mode="lines"`` (texels).
    max_gap : widest crack opening, × h (``sim.post.widen_to``).
    min_gap : narrowest crack opening away from crack tips, × h (0: as the simulation
        opened it; an artistic floor for faint late cracks, ``sim.post.GapShape``).
    wall_depth : crack depth below the surface where the gap is widest, × h (narrower
        gaps are shallower in proportion, so grooves close at crack tips).
    curl_lift, curl_falloff, curl_rings : curling of crack rims (Fig. 13); lift 0 = none.
    curl_smooth : smoothing steps of the curl heights over S's edges (``sim.post.curl``'s
        ``smooth``): smooth rims instead of the ring rule's per-vertex speckle.
    finish : finish cracks after the simulation (§5).
    ao_strength, ao_radius_px : ambient occlusion darkening from crack depth.
    padding_px : edge padding beyond islands, None = :func:`baker.pipeline.pad.padding_for`.
    unwrap_timeout_s : time limit of the xatlas subprocess.
    meters_per_unit : the input's unit in metres, replacing what the file says (glTF:
        1.0; other formats: unknown); None keeps the file's.  Recorded in the result and
        the manifest, written as glTF's node scale and USD's ``metersPerUnit``.
    """

    resolution: int = param(2048, ge=16, le=16384)
    supersample: int = param(2, choices=(1, 2, 4))
    output_faces: int | None = param(2000, ge=4, optional=True)
    keep_uvs: bool = False
    preset_colors: bool = False
    sim_triangles: int = param(20000, ge=8)
    normal_convention: str = param("opengl", choices=("opengl", "directx"))
    data_format: str = param("png16", choices=("png16", "exr"))
    mask_mode: str = param("gaps", choices=("gaps", "lines"))
    line_width_px: float = param(2.0, gt=0)
    max_gap: float = param(0.6, gt=0)
    min_gap: float = param(0.0, ge=0)
    wall_depth: float = param(1.5, ge=0)
    curl_lift: float = param(0.0, ge=0)
    curl_falloff: float = param(0.5, ge=0, le=1)
    curl_rings: int = param(3, ge=0)
    curl_smooth: int = param(3, ge=0)
    finish: bool = True
    ao_strength: float = param(0.6, ge=0, le=1)
    ao_radius_px: float = param(3.0, ge=0)
    padding_px: int | None = param(None, ge=0, optional=True)
    unwrap_timeout_s: float = param(120.0, gt=0)
    meters_per_unit: float | None = param(None, gt=0, optional=True)

    def __post_init__(self):
        check_params(self)
        if self.min_gap >= self.max_gap:
            raise ValueError(f"BakeSettings.min_gap: expected less than max_gap "
                             f"({self.max_gap!r}), got {self.min_gap!r}")

    @property
    def padding(self) -> int:
        """Edge padding in texels: ``padding_px``, or the default for the resolution."""
        return self.padding_px if self.padding_px is not None else padding_for(self.resolution)


@dataclass(frozen=True)
class Pass:
    """One simulation pass: its parameters, its stress fields and whether the stress is
    reset before it (``Simulation.run(reset_stress=...)``, Fig. 9's second pass).

    Fields may be :class:`baker.pipeline.fields.AtlasBoundField` s; the bake binds them to
    the output atlas.
    """

    params: SimParams
    fields: tuple[StressField, ...]
    reset_stress: bool = False

    def __post_init__(self):
        if not isinstance(self.params, SimParams):
            raise ValueError(f"Pass.params: expected a sim.SimParams, got "
                             f"{type(self.params).__name__}")
        fields = tuple(self.fields) if isinstance(self.fields, Sequence) else None
        if fields is None or not all(isinstance(f, StressField) for f in fields):
            raise ValueError(f"Pass.fields: expected a sequence of sim.StressField, got "
                             f"{self.fields!r}")
        object.__setattr__(self, "fields", fields)
        object.__setattr__(self, "reset_stress", bool(self.reset_stress))
