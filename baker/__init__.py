"""crackbake's baker: a mesh and a preset in, game-ready cracked assets out.

Rooms (docs/architecture.md):

* :mod:`baker.pipeline` — the bake, in memory: load and repair, simplify, unwrap,
  tangents, simulation mesh and lift, simulate (``sim``), assemble, rasterise (moderngl), pad,
  maps → :class:`~baker.pipeline.bake.BakeResult`.
* :mod:`baker.package` — a pure ``gather`` from a bake to an
  :class:`~baker.package.asset.AssetPackage` (material, data maps, crack graph, engine
  profiles and names).
* :mod:`baker.formats` — serialising: images (OpenImageIO), glTF and USD readers, writers
  and validators, records, atomic writes, the writer registry.
* :mod:`baker.app` — the public API, the ``crackbake`` command line, batches, progress,
  the preview, presets and the procedural built-in assets.

The public API, importable from here::

    from baker import bake_asset, write_asset
    written = write_asset(bake_asset("rock.obj", "mud"), "out/rock", formats=("glb",))
"""

from __future__ import annotations

import importlib

_EXPORTS = {"bake_asset": "baker.app.api", "write_asset": "baker.app.api",
            "package_asset": "baker.app.api", "BakedAsset": "baker.app.api",
            "WrittenAsset": "baker.app.api", "load_preset": "baker.app.presets",
            "apply_overrides": "baker.app.presets", "list_presets": "baker.app.presets"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:   # imported on first use: `import baker` stays light
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
