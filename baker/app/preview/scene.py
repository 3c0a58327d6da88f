"""What the preview draws: a triangle soup with its metallic-roughness material, read from
a glTF (:mod:`baker.formats.gltf_read`) or USD (:mod:`baker.formats.usd_read`) asset.

* **glTF**: the first ``TRIANGLES`` primitive of the first mesh node reached from the
  scene's root nodes (node transforms composed, so a Z-up asset's −90° X rotation
  applies), ``POSITION``, ``NORMAL`` (computed from the faces if absent), ``TANGENT``
  (normal mapping is off without it), ``TEXCOORD_0`` and the material:
  ``baseColorTexture`` × ``baseColorFactor`` (sRGB), ``normalTexture`` (its ``scale``;
  ``extras.crackbake.normal_green_down`` flips green), ``occlusionTexture`` (R,
  ``strength``) and ``metallicRoughnessTexture`` (G, B) × factors.  The ``LINES`` crack
  mesh is not drawn: the cracks are already in the textures.  A tileable material's
  sample (root ``extras.crackbake.tile``, or in USD the default prim's custom data) is
  shown repeated 3 × 3 (:func:`repeat_tile`).
* **USD**: the first ``UsdGeom.Mesh`` (world transform, Z-up turned Y-up) and its bound
  ``UsdPreviewSurface``: ``diffuseColor``, ``normal`` (the texture's ``scale`` / ``bias``),
  ``occlusion``, ``roughness`` and ``metallic``, each a texture channel or a constant; the
  default prim's ``customData["crackbake"]["extras"]`` (a tile's sample: ``tile``) as
  ``extras``.

Images are decoded with :func:`baker.formats.images.decode_image`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from baker.formats.gltf_read import GltfError, read_gltf
from baker.formats.images import decode_image
from baker.formats.usd_read import UsdReadError, read_usd_mesh

GLTF_SUFFIXES = (".glb", ".gltf")
USD_SUFFIXES = (".usda", ".usdc", ".usdz", ".usd")


class PreviewError(ValueError):
    """The file cannot be previewed (missing, unreadable or unsupported); names the file."""


@dataclass
class Texture:
    """An RGBA uint8 image (H, W, 4) plus how to read it."""

    pixels: np.ndarray
    srgb: bool = False


@dataclass
class Scene:
    """Triangle soup (3 corners per face, float64) and material, ready to draw."""

    positions: np.ndarray                   # (3F, 3)
    normals: np.ndarray                     # (3F, 3)
    tangents: np.ndarray | None             # (3F, 4), w = ±1
    uv: np.ndarray                          # (3F, 2), (0, 0) = first image row
    base: Texture | None = None
    normal: Texture | None = None
    occlusion: Texture | None = None
    rough: Texture | None = None            # roughness and metal texture
    base_factor: tuple = (1.0, 1.0, 1.0)
    normal_scale: tuple = (2.0, 2.0, 2.0)   # n = tex · scale + bias
    normal_bias: tuple = (-1.0, -1.0, -1.0)
    occlusion_channel: int = 0
    occlusion_strength: float = 1.0
    rough_channel: int = 1
    metal_channel: int = 2
    roughness_factor: float = 1.0
    metallic_factor: float = 1.0
    metal_from_texture: bool = True
    extras: dict = field(default_factory=dict)


def load_scene(path) -> Scene:
    """Read the mesh and material of ``path`` (see the module notes)."""
    p = Path(path)
    if not p.is_file():
        raise PreviewError(f"{p}: no such file")
    suffix = p.suffix.lower()
    try:
        if suffix in GLTF_SUFFIXES:
            scene = _from_gltf(p)
        elif suffix in USD_SUFFIXES:
            scene = _from_usd(p)
        else:
            raise PreviewError(f"{p}: unsupported file type {suffix or '(none)'!r}; expected "
                               f"one of {', '.join(GLTF_SUFFIXES + USD_SUFFIXES)}")
    except PreviewError:
        raise
    except (GltfError, UsdReadError) as exc:
        raise PreviewError(str(exc)) from exc
    except Exception as exc:   # malformed JSON fields, truncated buffers, bad images, ...
        raise PreviewError(f"{p}: cannot read the asset: {type(exc).__name__}: {exc}") from exc
    _check_scene(p, scene)
    return scene


# --------------------------------------------------------------------------- helpers

def rgba8(pixels: np.ndarray) -> np.ndarray:
    """(H, W, C) floats in [0, 1] → (H, W, 4) uint8 (grey replicated, alpha 1 added)."""
    a = np.asarray(pixels, np.float32)
    c = a.shape[2]
    if c == 1:
        a = np.concatenate([a, a, a, np.ones_like(a)], axis=2)
    elif c == 2:
        a = np.concatenate([a[..., :1]] * 3 + [a[..., 1:2]], axis=2)
    elif c == 3:
        a = np.concatenate([a, np.ones_like(a[..., :1])], axis=2)
    else:
        a = a[..., :4]
    return np.ascontiguousarray(np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8))


def _vertex_normals(pos: np.ndarray, tris: np.ndarray) -> np.ndarray:
    fn = np.cross(pos[tris[:, 1]] - pos[tris[:, 0]], pos[tris[:, 2]] - pos[tris[:, 0]])
    n = np.zeros_like(pos)
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    return n


def unit(a: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows become +Z)."""
    a = np.asarray(a, np.float64)
    length = np.linalg.norm(a, axis=1, keepdims=True)
    return np.where(length > 1e-20, a / np.maximum(length, 1e-20), np.array([0.0, 0.0, 1.0]))


def _transform(scene_pos, normals, tangents, m4: np.ndarray):
    """Apply a column-convention 4×4 transform to positions, normals and tangents."""
    m3 = m4[:3, :3]
    pos = scene_pos @ m3.T + m4[:3, 3]
    det = np.linalg.det(m3)
    if abs(det) < 1e-300:
        raise PreviewError("degenerate (singular) mesh transform")
    nrm = unit(normals @ np.linalg.inv(m3))          # (M⁻¹)ᵀ n, row-wise
    tan = None
    if tangents is not None:
        tan = np.column_stack([unit(tangents[:, :3] @ m3.T),
                               tangents[:, 3] * (1.0 if det > 0 else -1.0)])
    return pos, nrm, tan


def repeat_tile(s: Scene, copies: int) -> Scene:
    """A tileable material's sample (``extras["tile"]``: its ``copies`` per side) shown
    ``copies`` × ``copies`` times instead: the plane scaled about its centre and its UVs
    with it (the REPEAT sampler tiles the maps)."""
    have = int(s.extras.get("tile", {}).get("copies", 2))
    k = copies / have
    centre = 0.5 * (s.positions.min(axis=0) + s.positions.max(axis=0))
    pos = centre + (s.positions - centre) * np.array([k, 1.0, k])
    return dataclasses.replace(s, positions=pos, uv=s.uv * k)


def _check_scene(p: Path, s: Scene) -> None:
    if len(s.positions) < 3:
        raise PreviewError(f"{p}: the mesh has no triangles")
    for name in ("positions", "normals", "uv"):
        if not np.all(np.isfinite(getattr(s, name))):
            raise PreviewError(f"{p}: non-finite {name}")


# --------------------------------------------------------------------------- glTF

def _from_gltf(p: Path) -> Scene:
    g = read_gltf(p)
    doc = g.doc
    mesh_i, prim_i, world = g.first_triangles()
    prim = doc["meshes"][mesh_i]["primitives"][prim_i]
    attrs = prim["attributes"]
    pos = g.accessor(attrs["POSITION"]).astype(np.float64)[:, :3]
    nv = len(pos)
    if "indices" in prim:
        idx = g.accessor(prim["indices"]).astype(np.int64).reshape(-1)
    else:
        idx = np.arange(nv, dtype=np.int64)
    idx = idx[: len(idx) // 3 * 3]
    if len(idx) and (idx.min() < 0 or idx.max() >= nv):
        raise PreviewError(f"{p}: indices out of range")
    tris = idx.reshape(-1, 3)
    nrm = g.accessor(attrs["NORMAL"])[:, :3] if "NORMAL" in attrs else _vertex_normals(pos, tris)
    tan = g.accessor(attrs["TANGENT"])[:, :4].astype(np.float64) if "TANGENT" in attrs else None
    if tan is not None:
        tan[:, 3] = np.where(tan[:, 3] < 0, -1.0, 1.0)
    uv = g.accessor(attrs["TEXCOORD_0"])[:, :2] if "TEXCOORD_0" in attrs else np.zeros((nv, 2))
    pos, nrm, tan = _transform(pos, nrm, tan, world)

    def image(texture_index: int) -> np.ndarray:
        data, hint = g.image_bytes(g.texture_image(texture_index))
        return rgba8(decode_image(data, hint))

    s = Scene(positions=pos[idx], normals=nrm[idx], tangents=None if tan is None else tan[idx],
              uv=np.asarray(uv, np.float64)[idx])
    root = doc.get("extras", {}).get("crackbake", {})
    s.extras = dict(root) if isinstance(root, dict) else {}
    mat_i = prim.get("material")
    if mat_i is None:
        return s
    mat = doc["materials"][mat_i]
    pbr = mat.get("pbrMetallicRoughness", {})
    f = pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))
    s.base_factor = tuple(float(v) for v in f[:3])
    s.metallic_factor = float(pbr.get("metallicFactor", 1.0))
    s.roughness_factor = float(pbr.get("roughnessFactor", 1.0))
    if "baseColorTexture" in pbr:
        s.base = Texture(image(pbr["baseColorTexture"]["index"]), srgb=True)
    if "metallicRoughnessTexture" in pbr:
        s.rough = Texture(image(pbr["metallicRoughnessTexture"]["index"]))
    if "occlusionTexture" in mat:
        occ = mat["occlusionTexture"]
        s.occlusion_strength = float(occ.get("strength", 1.0))
        if s.rough is not None and g.texture_image(occ["index"]) == \
                g.texture_image(pbr["metallicRoughnessTexture"]["index"]):
            s.occlusion = s.rough                     # the shared ORM image
        else:
            s.occlusion = Texture(image(occ["index"]))
    if "normalTexture" in mat and tan is not None:
        nt = mat["normalTexture"]
        k = float(nt.get("scale", 1.0))
        down = bool((nt.get("extras", {}).get("crackbake", {}) or {}).get(
            "normal_green_down", False))
        g_sign = -1.0 if down else 1.0
        s.normal = Texture(image(nt["index"]))
        s.normal_scale = (2.0 * k, 2.0 * k * g_sign, 2.0)
        s.normal_bias = (-k, -k * g_sign, -1.0)
    return s


# --------------------------------------------------------------------------- USD

_CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3, "rgb": 0}


def _from_usd(p: Path) -> Scene:
    m = read_usd_mesh(p)
    nrm = m.normals
    if nrm is None:   # smooth normals over the shared points
        nrm = _vertex_normals(m.points, m.corner_vertex.reshape(-1, 3))[m.corner_vertex]
    pos, nrm, tan = _transform(m.points[m.corner_vertex], nrm, m.tangents, m.world)
    s = Scene(positions=pos, normals=nrm, tangents=tan, uv=m.uv, extras=dict(m.extras))
    if not m.surface:
        return s
    images: dict[str, np.ndarray] = {}

    def load(tex) -> np.ndarray:
        if tex.resolved not in images:
            images[tex.resolved] = rgba8(decode_image(tex.data, tex.resolved))
        return images[tex.resolved]

    def texture(name):
        v = m.surface.get(name)
        return (v, None) if hasattr(v, "resolved") else (None, v)

    tex, v = texture("diffuseColor")
    if tex is not None:
        s.base = Texture(load(tex), srgb=tex.colorspace != "raw")
        s.base_factor = tuple((tex.scale or (1.0, 1.0, 1.0, 1.0))[:3])
    elif v is not None:
        s.base_factor = tuple(float(x) for x in tuple(v)[:3])
    else:
        s.base_factor = (0.18, 0.18, 0.18)

    tex, _ = texture("normal")
    if tex is not None and tan is not None:
        s.normal = Texture(load(tex))
        s.normal_scale = tuple((tex.scale or (2.0, 2.0, 2.0, 1.0))[:3])
        s.normal_bias = tuple((tex.bias or (-1.0, -1.0, -1.0, 0.0))[:3])

    tex, _ = texture("occlusion")
    if tex is not None:
        s.occlusion = Texture(load(tex))
        s.occlusion_channel = _CHANNELS.get(tex.output, 0)

    rough, rv = texture("roughness")
    metal, mv = texture("metallic")
    if rough is not None:
        s.rough = Texture(load(rough))
        s.rough_channel = _CHANNELS.get(rough.output, 1)
        if metal is not None and metal.resolved == rough.resolved:
            s.metal_channel = _CHANNELS.get(metal.output, 2)
        else:
            s.metal_from_texture = False
            s.metallic_factor = float(mv) if mv is not None else 0.0
    else:
        s.roughness_factor = float(rv) if rv is not None else 0.5
        s.metal_from_texture = False
        s.metallic_factor = float(mv) if mv is not None else 0.0
    return s
