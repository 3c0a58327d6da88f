"""Shared test fixtures and helpers (imported by the tests as ``conftest``).

Environment skips.  A test that needs something the package does not declare (an EGL
driver, ``godot3-server``, Node with npm for the Khronos validator, Chromium, the real
meshes in ``../shared/meshes``) asks for it with :func:`require` (or a fixture built on
it): a user's plain run skips it with the reason, and ``.ci/run`` sets
``CRACKBAKE_REQUIRE_ALL=1``, which turns that skip — and any other skip, by the hook at
the end of this file — into a failure, so CI is never green for want of a tool.  Declared
dependencies (pxr, trimesh, …) are imported plainly, never ``importorskip``-ed.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import zipfile
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest

from baker.pipeline import raster

#: The repository root.
REPO = Path(__file__).resolve().parents[1]
#: Real meshes made elsewhere (../shared/meshes, see its README); absent in a fresh clone.
MESHES = REPO.parent / "shared" / "meshes"
#: Meshes that broke the code once, each with a test named after the bug (tests/data/README.md).
DATA = REPO / "tests" / "data"
#: Set to 1 by .ci/run: every environment skip is a failure (module notes).
REQUIRE_ALL = "CRACKBAKE_REQUIRE_ALL"

T = TypeVar("T")


def require_all() -> bool:
    """True when ``$CRACKBAKE_REQUIRE_ALL`` is set to anything but empty or ``0``."""
    return os.environ.get(REQUIRE_ALL, "") not in ("", "0")


def require(thing: T, reason: str) -> T:
    """``thing`` when it is truthy; else skip the test with ``reason`` (say what is missing
    and how to get it), or fail it under ``CRACKBAKE_REQUIRE_ALL=1``.  For what a test
    needs from the environment, not for the package's declared dependencies, e.g.
    ``godot = require(shutil.which("godot3-server"), "godot3-server is not installed")``."""
    if thing:
        return thing
    if require_all():
        pytest.fail(f"{reason} [{REQUIRE_ALL}=1: a missing tool fails the test]", pytrace=False)
    pytest.skip(reason)


def require_tool(name: str, why: str) -> str:
    """The path of the executable ``name`` on PATH (:func:`require`: skip or fail)."""
    return require(shutil.which(name), f"`{name}` is not on PATH: {why}")


def egl_or_skip():
    """The process's EGL context, or skip (fail under CRACKBAKE_REQUIRE_ALL) with the
    message saying what to install."""
    try:
        return raster.gl_context()
    except raster.EGLUnavailable as exc:
        return require(None, str(exc))


def shared_mesh(name: str) -> Path:
    """``../shared/meshes/<name>``, or skip (fail under CRACKBAKE_REQUIRE_ALL) when absent."""
    path = MESHES / name
    return require(path if path.exists() else None,
                   f"{path} is absent (../shared/meshes is not in a fresh clone)")


#: PNG chunks that say how to read the values as colour (docs/conventions.md, "colour spaces").
COLOUR_CHUNKS = frozenset({"sRGB", "gAMA", "cHRM", "iCCP"})
#: What an sRGB-tagged PNG carries (OpenImageIO 3.2, baker/formats/images.py).
SRGB_CHUNKS = frozenset({"sRGB", "gAMA", "cHRM"})


def png_chunks(data: bytes) -> list[str]:
    """Chunk types of PNG ``data``, in order (walks the chunk list)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, types = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        types.append(data[pos + 4:pos + 8].decode("ascii"))
        pos += 12 + length
    assert pos == len(data) and types[0] == "IHDR" and types[-1] == "IEND", types
    return types


def _glb_images(data: bytes) -> dict[str, bytes]:
    """Embedded images of a GLB by the material slots that use them (glTF 2.0 §4.4)."""
    (n,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + n])
    binary = data[28 + n:]
    mat = doc["materials"][0]
    slots = {**mat.get("pbrMetallicRoughness", {}), **mat}
    out = {}
    for slot in ("baseColorTexture", "normalTexture", "occlusionTexture",
                 "metallicRoughnessTexture"):
        img = doc["images"][doc["textures"][slots[slot]["index"]]["source"]]
        view = doc["bufferViews"][img["bufferView"]]
        start = view.get("byteOffset", 0)
        out[slot] = binary[start:start + view["byteLength"]]
    return out


def assert_colour_tags(folder: Path) -> int:
    """Every PNG an asset folder ships — as a file, embedded in a ``.glb`` or packed in a
    ``.usdz`` — carries colour chunks only when it is the base colour, and then exactly
    sRGB's (docs/conventions.md, "colour spaces"); roles come from the asset's manifest.
    Returns how many PNGs were checked."""
    (manifest,) = Path(folder).glob("*_manifest.json")
    roles = {f["path"]: f["role"] for f in json.loads(manifest.read_text())["files"]}
    pngs: list[tuple[str, bool, bytes]] = []   # (where, is base colour, bytes)
    for path, role in roles.items():
        f = Path(folder) / path
        if f.suffix == ".png":
            pngs.append((path, role == "base colour", f.read_bytes()))
        elif f.suffix == ".glb":
            pngs += [(f"{path}:{slot}", slot == "baseColorTexture", data)
                     for slot, data in _glb_images(f.read_bytes()).items()]
        elif f.suffix == ".usdz":
            with zipfile.ZipFile(f) as z:
                pngs += [(f"{path}:{n}", roles[n] == "base colour", z.read(n))
                         for n in z.namelist() if n.endswith(".png")]
    assert any(base for _, base, _ in pngs), "no base colour among the shipped PNGs"
    for where, base, data in pngs:
        tags = set(png_chunks(data)) & COLOUR_CHUNKS
        assert tags == (SRGB_CHUNKS if base else set()), (where, sorted(tags))
    return len(pngs)


def normal_height_agreement(normal: np.ndarray, height: np.ndarray, where: np.ndarray
                            ) -> tuple[float, float]:
    """(r_x, r_y): correlations, over the texels ``where`` that the map tilts, of a
    tangent-space normal map's red and green (``normal`` (R, R, ≥3) in [0, 1]) with the
    slopes of ``height`` (R, R) that an OpenGL map (docs/conventions.md, "normal green
    channel") encodes there: n ∝ (−∂h/∂x, −∂h/∂y, 1), x = +u (image right), y = −v (up).
    Both ≈ +0.5 for a correct +Y map; r_y < 0 for a DirectX map (or a flipped bitangent)."""
    dh_drow, dh_dcol = np.gradient(height.astype(np.float64))
    n = 2.0 * normal[..., :2].astype(np.float64) - 1.0
    sel = where & (np.abs(n).sum(axis=-1) > 0.05)
    r_x = np.corrcoef(n[..., 0][sel], -dh_dcol[sel])[0, 1]
    r_y = np.corrcoef(n[..., 1][sel], dh_drow[sel])[0, 1]      # −∂h/∂y = +∂h/∂row
    return float(r_x), float(r_y)


def faces_without_texels(result, grid: int = 12) -> np.ndarray:
    """The output faces of a bake on which no bilinear sample reads a texel of the face's
    own UV chart: (k,) face indices.  Points on a barycentric grid of each face's UV
    triangle (corners included); a point's bilinear footprint is the 2 × 2 texels around
    it; a texel counts when it is covered (``result.coverage`` > 0) and owned by the
    face's chart (``result.charts``, charts by ``baker.pipeline.charts.uv_charts``)."""
    from baker.pipeline.charts import uv_charts

    L = result.L
    H, W = result.coverage.shape
    chart = uv_charts(L.atlas_faces, L.uv, L.vmapping)
    i, j = np.meshgrid(np.arange(grid + 1), np.arange(grid + 1), indexing="ij")
    keep = i + j <= grid
    b = np.stack([grid - i[keep] - j[keep], i[keep], j[keep]], 1) / grid      # (P, 3)
    tri = L.uv[L.atlas_faces] * (W, H)                                           # (m, 3, 2)
    pts = np.einsum("pk,mkd->mpd", b, tri) - 0.5                                 # texel grid
    good = (result.coverage > 0) & (result.charts >= 0)
    ok = np.zeros(tri.shape[0], bool)
    x0, y0 = np.floor(pts[..., 0]).astype(int), np.floor(pts[..., 1]).astype(int)
    for dy in (0, 1):
        for dx in (0, 1):
            x, y = np.clip(x0 + dx, 0, W - 1), np.clip(y0 + dy, 0, H - 1)
            ok |= (good[y, x] & (result.charts[y, x] == chart[:, None])).any(axis=1)
    return np.flatnonzero(~ok)


@pytest.fixture(scope="session")
def gl():
    """A real moderngl EGL context (skips when none can be made)."""
    return egl_or_skip()


@pytest.fixture(scope="session")
def meshes() -> Path:
    """The ../shared/meshes folder (skips when absent, fails under CRACKBAKE_REQUIRE_ALL)."""
    return require(MESHES if MESHES.is_dir() else None,
                   f"test meshes not found at {MESHES} (../shared/meshes is not in a fresh clone)")


@pytest.fixture(scope="session")
def gltf_validator() -> Path:
    """The Khronos glTF validator's package folder, installed into the user cache on first
    use; skips (fails under CRACKBAKE_REQUIRE_ALL) when Node is missing, or npm when it
    must install, or the install fails, with the validator's own one-line reason."""
    from baker.formats.gltf_validate import ValidatorUnavailable, find_validator

    require_tool("node", "the Khronos glTF validator runs on Node.js")
    try:
        return find_validator()
    except ValidatorUnavailable as exc:
        return require(None, str(exc))


def mud_passes():
    """One pass of uniform-shrinkage mud (the paper's Fig. 11 material)."""
    from baker.pipeline.settings import Pass
    from sim import SimParams, UniformShrinkage

    return [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]


@pytest.fixture(scope="session")
def tile_bake(gl):
    """A small real bake of an open 1 × 1 tile (free boundaries), 128², in memory."""
    from baker.pipeline.bake import bake
    from baker.pipeline.load import load_mesh_arrays
    from baker.pipeline.settings import BakeSettings
    from sim import primitives

    pos, faces = primitives.plane(8, jitter=0.0)
    s = BakeSettings(resolution=128, supersample=2, sim_triangles=3000, output_faces=None)
    return bake(load_mesh_arrays(pos, faces, name="tile"), passes=mud_passes(), settings=s,
                seed=4)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under ``CRACKBAKE_REQUIRE_ALL``, a skip that did not come through :func:`require`
    (a ``skipif`` marker, a bare ``pytest.skip``, an ``importorskip``) fails the test too."""
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped and require_all() and not hasattr(rep, "wasxfail"):
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        rep.outcome = "failed"
        rep.longrepr = f"skipped under {REQUIRE_ALL}=1, which allows no skip: {reason}"
