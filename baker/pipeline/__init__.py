"""The bake pipeline: stages with typed hand-offs, all in memory (docs/architecture.md).

    load (+ repair, input textures) → output_mesh (simplify, unwrap, tangents) →
    simulate (isotropic S + lift, passes, finish; widen, walls, curl) → assembly → raster →
    pad → maps  =  :func:`bake` → :class:`BakeResult`

Modules: :mod:`.load`, :mod:`.repair`, :mod:`.input_textures`, :mod:`.simplify`,
:mod:`.unwrap`, :mod:`.tangents`, :mod:`.output_mesh`, :mod:`.lift`, :mod:`.simulate`,
:mod:`.fields` (atlas-bound stress fields), :mod:`.assembly`, :mod:`.raster` (moderngl),
:mod:`.pad`, :mod:`.maps` (the map definitions), :mod:`.settings`, :mod:`.bake` (the
orchestrator).  The names below are imported on first use, so importing one stage does
not import them all.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "bake": "bake", "BakeResult": "bake", "STAGES": "bake",
    "BakeSettings": "settings", "Pass": "settings",
    "LoadedMesh": "load", "InputError": "load", "load_mesh": "load", "load_mesh_arrays": "load",
    "BakedMap": "maps", "MAPS": "maps", "OutputMesh": "output_mesh",
    "AtlasBoundField": "fields", "ImageStress": "fields",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
