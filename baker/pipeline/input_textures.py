"""The base-colour texture of each part of an input mesh file.

trimesh decodes images only when Pillow is installed, so the texture is looked up from
the file itself: OBJ ``mtllib``/``map_Kd``, PLY ``comment TextureFile``, glTF
``materials[i].pbrMetallicRoughness.baseColorTexture`` (by material name, through the
shared reader :mod:`baker.formats.gltf_read`).  A texture file beside the mesh is
returned as its path; an image embedded in a GLB or a ``data:`` URI is decoded
(:func:`baker.formats.images.decode_image`).
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

from baker.formats.gltf_read import read_gltf
from baker.formats.images import decode_image


class TextureResolver:
    """Find the base-colour texture of each trimesh geometry of one file.

    trimesh decodes images only when Pillow is installed, so the texture is looked up
    here from the file itself: OBJ ``mtllib``/``map_Kd``, PLY ``comment TextureFile``,
    glTF ``materials[i].pbrMetallicRoughness.baseColorTexture`` (by material name).
    """

    def __init__(self, src: Path, suffix: str):
        self.src = src
        self.suffix = suffix
        self.problems: dict[str, int] = {}
        self._cache: dict = {}
        self._by_material: dict[str, object] | None = None
        self._single: object = None

    def lookup(self, geom):
        if self._by_material is None:
            self._by_material = {}
            try:
                if self.suffix == ".obj":
                    self._index_obj()
                elif self.suffix == ".ply":
                    self._index_ply()
                elif self.suffix in (".gltf", ".glb"):
                    self._index_gltf()
            except (OSError, ValueError, KeyError, IndexError, TypeError, struct.error):
                self.problems["missing_textures"] = self.problems.get("missing_textures", 0) + 1
        mat = getattr(getattr(geom, "visual", None), "material", None)
        name = getattr(mat, "name", None)
        ref = self._by_material.get(name, self._single) if name is not None else self._single
        return self._resolve(ref)

    # -- references are ("path", Path) or ("image", gltf image index)
    def _resolve(self, ref):
        if ref is None:
            return None
        if ref in self._cache:
            return self._cache[ref]
        kind, value = ref
        out = None
        if kind == "path":
            out = value if value.is_file() else None
        elif kind == "image":
            out = self._decode_gltf_image(value)
        if out is None:
            self.problems["missing_textures"] = self.problems.get("missing_textures", 0) + 1
        self._cache[ref] = out
        return out

    def _index_obj(self):
        text = self.src.read_text(errors="replace")
        refs = []
        for line in text.splitlines():
            if line.startswith("mtllib"):
                rest = line[6:].strip()
                # one name that may contain spaces, else several names
                refs += [rest] if (self.src.parent / rest).is_file() else rest.split()
        for ref in refs:
            mtl = self.src.parent / ref
            if not mtl.is_file():
                continue
            current = None
            for line in mtl.read_text(errors="replace").splitlines():
                s = line.strip()
                if s.startswith("newmtl"):
                    current = s[6:].strip()
                elif s.lower().startswith("map_kd") and current is not None:
                    fname = _strip_map_options(s[6:].strip())
                    if fname:
                        self._by_material[current] = ("path", (mtl.parent / fname))
        if len(set(self._by_material.values())) == 1:
            self._single = next(iter(self._by_material.values()))

    def _index_ply(self):
        with open(self.src, "rb") as fh:
            header = fh.read(65536).split(b"end_header", 1)[0].decode("latin-1")
        for line in header.splitlines():
            m = re.match(r"\s*comment\s+TextureFile\s+(.+?)\s*$", line)
            if m:
                self._single = ("path", self.src.parent / m.group(1))
                break

    def _index_gltf(self):
        self._gltf = read_gltf(self.src)
        doc = self._gltf.doc
        refs = {}
        for i, mat in enumerate(doc.get("materials", [])):
            info = mat.get("pbrMetallicRoughness", {}).get("baseColorTexture")
            if info is None:
                continue
            source = doc.get("textures", [])[info["index"]].get("source")
            if source is None:
                continue
            refs.setdefault(mat.get("name", f"material_{i}"), ("image", int(source)))
        self._by_material = refs
        if len(set(refs.values())) == 1:
            self._single = next(iter(refs.values()))

    def _decode_gltf_image(self, index: int):
        """The image's file (external URI) or its decoded pixels (embedded); None when
        it cannot be decoded."""
        external = self._gltf.image_uri_file(index)
        if external is not None:
            return external
        data, hint = self._gltf.image_bytes(index)
        try:
            return decode_image(data, hint)
        except OSError:
            return None


def _strip_map_options(rest: str) -> str:
    """The file name of an MTL ``map_*`` statement (options such as ``-s 1 1 1`` removed;
    the name may contain spaces)."""
    nargs = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1,
             "-imfchan": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1, "-type": 1}
    tokens = rest.split(" ")
    i = 0
    while i < len(tokens) and tokens[i].startswith("-") and tokens[i] in nargs:
        n = nargs[tokens[i]]
        i += 1
        taken = 0
        while taken < n and i < len(tokens):  # -o/-s/-t take 1 to 3 numbers
            try:
                float(tokens[i])
            except ValueError:
                break
            i += 1
            taken += 1
    return " ".join(tokens[i:]).strip()
