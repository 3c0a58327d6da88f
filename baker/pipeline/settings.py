"""What a bake is asked to do: :class:`BakeSettings` (sizes, modes, the map formats) and
the simulation :class:`Pass` es (Iben & O'Brien 2009, §3.1; several passes on one cracked
mesh as in Fig. 9)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sim import SimParams, StressField

from .pad import padding_for


@dataclass(frozen=True)
class BakeSettings:
    """What to bake and how (geometry sizes are relative to S's mean edge length h).

    Attributes
    ----------
    resolution : texture size in texels (square).
    supersample : 1, 2 or 4 samples per texel side (anti-aliasing).
    output_faces : simplification target for L (faces), or None to keep the input mesh.
    keep_uvs : keep the input's own UVs (and mesh) as L instead of unwrapping.
    sim_triangles : target triangle count of the simulation mesh S.
    normal_convention : "opengl" (+Y, default) or "directx" (−Y).
    data_format : "png16" (16-bit PNG, normalised, range recorded) or "exr" (32-bit float,
        mesh units) for depth, height and curl.
    mask_mode : "gaps" (widened cracks with side walls) or "lines" (thin lines, glaze).
    line_width_px : crack line width for ``mask_mode="lines"`` (texels).
    max_gap : widest crack opening, × h (``sim.post.widen_to``).
    wall_depth : crack depth below the surface, × h.
    curl_lift, curl_falloff, curl_rings : curling of crack rims (Fig. 13); lift 0 = none.
    finish : finish cracks after the simulation (§5).
    ao_strength, ao_radius_px : ambient occlusion darkening from crack depth.
    padding_px : edge padding beyond islands, None = :func:`baker.pipeline.pad.padding_for`.
    unwrap_timeout_s : time limit of the xatlas subprocess.
    """

    resolution: int = 2048
    supersample: int = 2
    output_faces: int | None = 2000
    keep_uvs: bool = False
    sim_triangles: int = 20000
    normal_convention: str = "opengl"
    data_format: str = "png16"
    mask_mode: str = "gaps"
    line_width_px: float = 2.0
    max_gap: float = 0.6
    wall_depth: float = 1.5
    curl_lift: float = 0.0
    curl_falloff: float = 0.5
    curl_rings: int = 3
    finish: bool = True
    ao_strength: float = 0.6
    ao_radius_px: float = 3.0
    padding_px: int | None = None
    unwrap_timeout_s: float = 120.0

    def __post_init__(self):
        def need(ok, name, what):
            if not ok:
                raise ValueError(f"BakeSettings.{name}: expected {what}, got {getattr(self, name)!r}")

        need(16 <= self.resolution <= 16384, "resolution", "a texture size in [16, 16384]")
        need(self.supersample in (1, 2, 4), "supersample", "1, 2 or 4")
        need(self.output_faces is None or self.output_faces >= 4, "output_faces", "None or ≥ 4")
        need(self.sim_triangles >= 8, "sim_triangles", "≥ 8")
        need(self.normal_convention in ("opengl", "directx"), "normal_convention",
             "'opengl' or 'directx'")
        need(self.data_format in ("png16", "exr"), "data_format", "'png16' or 'exr'")
        need(self.mask_mode in ("gaps", "lines"), "mask_mode", "'gaps' or 'lines'")
        need(self.line_width_px > 0, "line_width_px", "> 0")
        need(self.max_gap > 0 and self.wall_depth >= 0, "max_gap", "max_gap > 0, wall_depth ≥ 0")
        need(self.curl_lift >= 0 and 0 <= self.curl_falloff <= 1 and self.curl_rings >= 0,
             "curl_lift", "curl_lift ≥ 0, curl_falloff in [0, 1], curl_rings ≥ 0")
        need(0 <= self.ao_strength <= 1 and self.ao_radius_px >= 0, "ao_strength",
             "ao_strength in [0, 1], ao_radius_px ≥ 0")
        need(self.padding_px is None or self.padding_px >= 0, "padding_px", "None or ≥ 0")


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
