"""The material (and base-colour texture) of each part of an input mesh file.

trimesh decodes images only when Pillow is installed, so the texture is looked up from
the file itself: OBJ ``mtllib``/``map_Kd``, PLY ``comment TextureFile``, glTF
``materials[i].pbrMetallicRoughness.baseColorTexture`` (by material name, through the
shared reader :mod:`baker.formats.gltf_read`).  A texture file beside the mesh is
returned as its path; an image embedded in a GLB or a ``data:`` URI is decoded
(:func:`baker.formats.images.decode_image`).

Materials (:class:`InputMaterial`) are read from the file too: glTF
``materials[i]`` (``baseColorFactor``, ``metallicFactor``, ``roughnessFactor``, their
textures; the glTF defaults where a field is absent), OBJ/MTL ``Kd`` and ``d`` (or
``Tr``), ``Ns`` (roughness = 1 − √(Ns/1000), the convention of Blender's OBJ importer),
``Pm``/``Pr`` (the PBR extension) and ``map_Kd``; a PLY ``TextureFile`` is a white material
with that texture.  A part whose material the file does not define (an OBJ whose MTL file
is missing, a glTF primitive without ``material``) has none.
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baker.formats.gltf_read import read_gltf
from baker.formats.images import decode_image


@dataclass(frozen=True, eq=False)
class InputMaterial:
    """One material of an input file.

    Attributes
    ----------
    name : str — the material's name in the file (``material_<i>`` for unnamed glTF ones).
    base_color_factor : (r, g, b, a) linear RGBA (glTF ``baseColorFactor``; OBJ ``Kd``,
        alpha ``d``).
    base_color_texture : Path, (H, W, C) float32 ndarray in [0, 1] (sRGB-encoded) or None.
    metallic : glTF ``metallicFactor`` (OBJ ``Pm``), None where the input says nothing.
    roughness : glTF ``roughnessFactor`` (OBJ ``Pr``, else from ``Ns``), None where the
        input says nothing.
    metallic_roughness_texture : Path, ndarray or None — glTF convention: G = roughness,
        B = metallic (linear).
    """

    name: str
    base_color_factor: tuple[float, float, float, float]
    base_color_texture: Path | np.ndarray | None
    metallic: float | None = None
    roughness: float | None = None
    metallic_roughness_texture: Path | np.ndarray | None = None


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
        """The base-colour texture of a trimesh geometry (path, pixels or None)."""
        self._index()
        mat = getattr(getattr(geom, "visual", None), "material", None)
        name = getattr(mat, "name", None)
        ref = self._by_material.get(name, self._single) if name is not None else self._single
        return self._resolve(ref)

    def material(self, geom) -> InputMaterial | None:
        """The :class:`InputMaterial` of a trimesh geometry, None when the file defines
        none for it."""
        self._index()
        mat = getattr(getattr(geom, "visual", None), "material", None)
        if self.suffix == ".ply":
            return None if self._single is None else self._cached(
                "TextureFile", lambda: InputMaterial("TextureFile", (1.0, 1.0, 1.0, 1.0),
                                                     self._resolve(self._single)))
        if self.suffix in (".gltf", ".glb"):
            i = self._gltf_material(mat)
            return None if i is None else self._cached(
                i, lambda: self._gltf_input_material(i, self._gltf.doc["materials"][i]))
        name = getattr(mat, "name", None)
        if name is None or name not in self._obj_fields:
            return None
        return self._cached(name, lambda: self._obj_material(name, self._obj_fields[name]))

    def _cached(self, key, make) -> InputMaterial:
        """One InputMaterial per material of the file (textures resolved on first use)."""
        if key not in self._materials:
            self._materials[key] = make()
        return self._materials[key]

    def _index(self):
        if self._by_material is None:
            self._by_material = {}
            self._materials: dict = {}
            self._obj_fields: dict[str, dict] = {}
            try:
                if self.suffix == ".obj":
                    self._index_obj()
                elif self.suffix == ".ply":
                    self._index_ply()
                elif self.suffix in (".gltf", ".glb"):
                    self._index_gltf()
            except (OSError, ValueError, KeyError, IndexError, TypeError, struct.error):
                self.problems["missing_textures"] = self.problems.get("missing_textures", 0) + 1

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
            current, fields = None, {}
            for line in mtl.read_text(errors="replace").splitlines():
                s = line.strip()
                if s.startswith("newmtl"):
                    current = s[6:].strip()
                    fields[current] = {}
                elif s.lower().startswith("map_kd") and current is not None:
                    fname = _strip_map_options(s[6:].strip())
                    if fname:
                        self._by_material[current] = ("path", (mtl.parent / fname))
                elif current is not None and s.split()[:1] in (["Kd"], ["d"], ["Tr"], ["Ns"],
                                                                ["Pm"], ["Pr"]):
                    key, *vals = s.split()
                    try:
                        fields[current][key] = [float(v) for v in vals]
                    except ValueError:
                        pass
            self._obj_fields.update(fields)
        if len(set(self._by_material.values())) == 1:
            self._single = next(iter(self._by_material.values()))

    def _obj_material(self, name: str, f: dict) -> InputMaterial:
        kd = (f.get("Kd") or [1.0, 1.0, 1.0])[:3]
        kd = kd + [kd[-1]] * (3 - len(kd))  # "Kd 0.5" means grey
        alpha = f["d"][0] if f.get("d") else (1.0 - f["Tr"][0] if f.get("Tr") else 1.0)
        rough = f["Pr"][0] if f.get("Pr") else (
            1.0 - math.sqrt(min(max(f["Ns"][0], 0.0), 1000.0) / 1000.0) if f.get("Ns")
            else None)
        ref = self._by_material.get(name)
        return InputMaterial(name, (*map(float, kd), float(alpha)),
                             self._resolve(ref) if ref is not None else None,
                             metallic=f["Pm"][0] if f.get("Pm") else None, roughness=rough)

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

    def _gltf_image(self, info):
        if info is None:
            return None
        source = self._gltf.doc.get("textures", [])[info["index"]].get("source")
        return None if source is None else self._resolve(("image", int(source)))

    def _gltf_input_material(self, i: int, mat: dict) -> InputMaterial:
        pbr = mat.get("pbrMetallicRoughness", {})
        factor = tuple(float(c) for c in pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0)))
        return InputMaterial(mat.get("name", f"material_{i}"), factor,
                             self._gltf_image(pbr.get("baseColorTexture")),
                             metallic=float(pbr.get("metallicFactor", 1.0)),
                             roughness=float(pbr.get("roughnessFactor", 1.0)),
                             metallic_roughness_texture=self._gltf_image(
                                 pbr.get("metallicRoughnessTexture")))

    def _gltf_material(self, mat) -> int | None:
        """Index of the file's material that trimesh parsed into ``mat`` (by name when
        the name is unique in the file, else the first whose factors trimesh kept)."""
        mats = self._gltf.doc.get("materials", []) if hasattr(self, "_gltf") else []
        if mat is None or not mats:
            return None
        name = getattr(mat, "name", None)
        named = [i for i, m in enumerate(mats) if m.get("name") == name]
        if name is not None and len(named) == 1:
            return named[0]
        want = getattr(mat, "baseColorFactor", None)
        for i, m in enumerate(mats):
            have = m.get("pbrMetallicRoughness", {}).get("baseColorFactor", (1, 1, 1, 1))
            if m.get("name") == name and (want is None or np.allclose(
                    np.asarray(want, float).ravel()[:4], np.round(np.asarray(have) * 255),
                    atol=1.0)):
                return i
        return named[0] if named else 0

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
