"""Pipeline records written beside every asset: ``cracks.json`` (the crack graph) and
``manifest.json`` (every file with its role, colour space, size and SHA-256).

Both are byte-deterministic (sorted keys, fixed float formatting) and written to a
temporary name, then renamed.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from baker.package.asset import AssetPackage, CrackGraph

from .atomic import write_text

CRACKS_FORMAT = "crackbake.cracks/1"
MANIFEST_FORMAT = "crackbake.manifest/1"


def _round(a: np.ndarray, digits: int = 7) -> list:
    return np.round(np.asarray(a, np.float64), digits).tolist()


def cracks_document(cracks: CrackGraph, meters_per_unit: float = 1.0) -> dict:
    """The crack graph as a JSON-ready dict (schema in the README).

    vertices: 3-D position on the output surface (mesh units) and UV (glTF convention);
    ``boundary``: "fixed", "free" or null.  edges: vertex pairs, birth event (1-based),
    normalised birth time in [0, 1], pass index and opening width (mesh units).  A tile's
    graph (``period`` set) is in tile coordinates (x, y in [0, Lx) × [0, Ly), height) and
    each edge has ``wrap``: the tiles to add to its second vertex to reach it from its
    first.
    """
    verts = [{"position": p, "uv": u, "boundary": (b or None)}
             for p, u, b in zip(_round(cracks.points), _round(cracks.uv),
                                np.asarray(cracks.boundary).tolist())]
    edges = [{"vertices": [int(a), int(b)], "birth_event": int(e), "birth_time": float(t),
              "pass": int(p), "opening": float(o)}
             for (a, b), e, t, p, o in zip(cracks.edges.tolist(),
                                           np.asarray(cracks.birth_event).tolist(),
                                           np.round(cracks.birth_time, 7).tolist(),
                                           np.asarray(cracks.pass_index).tolist(),
                                           np.round(cracks.opening, 9).tolist())]
    doc_tile = {}
    if cracks.period is not None:  # a tile: periodic, in tile coordinates
        doc_tile["period"] = [float(x) for x in cracks.period]
        for e, w in zip(edges, np.asarray(cracks.wrap).tolist()):
            e["wrap"] = [int(w[0]), int(w[1])]
    return {**doc_tile, "format": CRACKS_FORMAT, "units": {"position": "mesh units",
                                               "meters_per_unit": meters_per_unit,
                                               "uv": "glTF (0,0) top-left, v down",
                                               "opening": "mesh units",
                                               "birth_time": "normalised simulated time"},
            "events": int(cracks.events), "vertices": verts, "edges": edges}


def write_cracks_json(path, package: AssetPackage) -> Path:
    """Write ``package.cracks`` as ``cracks.json`` (atomically)."""
    return write_text(Path(path), json.dumps(cracks_document(package.cracks,
                                                             package.meters_per_unit),
                                             sort_keys=True, indent=1) + "\n")


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_manifest(path, entries: list[tuple[Path, str, str]], *, preset: str | None, seed: int,
                   tool_version: str, extra: dict | None = None) -> Path:
    """``entries``: (file, role, colour space) for every file of the output.  Paths are
    recorded relative to the manifest's folder."""
    path = Path(path)
    files = []
    for f, role, cs in sorted(entries, key=lambda e: str(e[0])):
        f = Path(f)
        files.append({"path": os.path.relpath(f, path.parent), "role": role,
                      "colorspace": cs, "bytes": f.stat().st_size, "sha256": sha256(f)})
    doc = {"format": MANIFEST_FORMAT, "tool": "crackbake", "tool_version": tool_version,
           "preset": preset, "seed": int(seed), "files": files, **(extra or {})}
    write_text(path, json.dumps(doc, sort_keys=True, indent=1) + "\n")
    return path
