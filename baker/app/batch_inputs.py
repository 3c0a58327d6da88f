"""An input mesh with the files it refers to, by content: what a batch job takes to a
worker that may not share the client's file system (:mod:`.batch_job`).

The files a mesh pulls in are those the loader reads (:mod:`baker.pipeline.load`,
:mod:`baker.pipeline.input_textures`): an OBJ's ``mtllib`` files and every ``map_*`` /
``bump`` / ``disp`` / ``decal`` image of those MTLs, a PLY's ``comment TextureFile``, a
glTF's external ``buffers[].uri`` and ``images[].uri`` (``data:`` URIs are inside the
file already; a GLB's own chunk too).  References are kept as written, relative to the
file that names them, so the bundle rebuilt in a fresh folder on the worker loads exactly
as the original (same bytes → same bake).  A reference that is missing on the client is
left out: the worker's loader then meets it missing, as a local bake would.
"""

from __future__ import annotations

import hashlib
import json
import posixpath
import re
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import unquote

from .batch_manifest import ManifestError

_MTL_MAPS = re.compile(r"^\s*(map_\w+|bump|disp|decal|refl|norm)\s+(.+?)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class InputBundle:
    """``name``: the mesh's file name; ``root``: the POSIX path of the mesh inside the
    bundle (``a/b/mesh.obj`` when a reference climbs out of the mesh's folder with
    ``..``); ``files``: bundle path → bytes, the mesh included."""

    name: str
    root: str
    files: dict[str, bytes]

    def digest(self) -> str:
        """SHA-256 over the bundle's paths and file hashes (order-independent): the input
        part of a job's hash, so a changed texture or MTL re-bakes the job."""
        doc = {p: hashlib.sha256(b).hexdigest() for p, b in self.files.items()}
        return hashlib.sha256(json.dumps([self.root, doc], sort_keys=True).encode()).hexdigest()

    def materialize(self, folder: Path) -> Path:
        """Write the bundle under ``folder`` (which must be empty); returns the mesh path."""
        for rel, data in self.files.items():
            p = folder / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        return folder / self.root


def _obj_refs(path: Path) -> list[str]:
    """``mtllib`` names of an OBJ (one name that may contain spaces, else several)."""
    refs = []
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("mtllib"):
            rest = line[6:].strip()
            refs += [rest] if (path.parent / rest).is_file() else rest.split()
    return refs


def _mtl_refs(path: Path) -> list[str]:
    from baker.pipeline.input_textures import _strip_map_options

    out = []
    for line in path.read_text(errors="replace").splitlines():
        m = _MTL_MAPS.match(line)
        if m:
            name = _strip_map_options(m.group(2))
            if name:
                out.append(name)
    return out


def _ply_refs(path: Path) -> list[str]:
    with open(path, "rb") as fh:
        header = fh.read(65536).split(b"end_header", 1)[0].decode("latin-1")
    m = re.search(r"^\s*comment\s+TextureFile\s+(.+?)\s*$", header, re.MULTILINE)
    return [m.group(1)] if m else []


def _gltf_refs(path: Path) -> list[str]:
    from baker.formats.gltf_read import read_gltf

    doc = read_gltf(path).doc
    uris = [b.get("uri") for b in doc.get("buffers", [])] + \
        [i.get("uri") for i in doc.get("images", [])]
    return [unquote(u) for u in uris if isinstance(u, str) and u and not u.startswith("data:")]


def _refs(path: Path) -> list[str]:
    """The references of one file, by its suffix; [] when it cannot be parsed (the
    worker's loader reports the problem in its own words)."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".obj":
            return _obj_refs(path)
        if suffix == ".mtl":
            return _mtl_refs(path)
        if suffix == ".ply":
            return _ply_refs(path)
        if suffix in (".gltf", ".glb"):
            return _gltf_refs(path)
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return []
    return []


def input_bundle(path) -> InputBundle:
    """Read the mesh ``path`` and every file it refers to (module notes).

    Raises OSError when the mesh itself cannot be read.  A reference given as an absolute
    path cannot travel (a worker could not find it at the same place): ManifestError.
    """
    src = Path(path).resolve()
    found: dict[PurePosixPath, Path] = {PurePosixPath(src.name): src}
    queue = [(PurePosixPath(src.name), src)]
    while queue:
        rel, file = queue.pop()
        for ref in _refs(file):
            ref = ref.replace("\\", "/")
            if PurePosixPath(ref).is_absolute():
                raise ManifestError(f"{file}: {ref!r}: expected a path relative to the file "
                                    "(an absolute path cannot travel to a worker)")
            target = (file.parent / ref).resolve()
            key = PurePosixPath(posixpath.normpath(str(rel.parent / ref)))
            if key in found or not target.is_file():
                continue
            found[key] = target
            if target.suffix.lower() == ".mtl":
                queue.append((key, target))
    # references that climb out (``../tex/a.png``) need as many folders above the mesh
    depth = max((sum(part == ".." for part in k.parts) for k in found), default=0)
    lift = PurePosixPath(*[f"d{i}" for i in range(depth)]) if depth else PurePosixPath()
    files = {posixpath.normpath(str(lift / k)): p.read_bytes() for k, p in found.items()}
    return InputBundle(src.name, posixpath.normpath(str(lift / src.name)), files)
