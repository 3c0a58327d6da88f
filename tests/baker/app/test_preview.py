"""Turntable previews of baked assets (baker.app.preview).

One real bake (an icosphere under uniform shrinkage, 128² maps) exported as ``.glb``,
``.gltf`` and ``.usdz`` serves every test.  The GL tests skip only when
:class:`baker.pipeline.raster.EGLUnavailable` is raised, with its message as the reason
(and fail then under CRACKBAKE_REQUIRE_ALL).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import COLOUR_CHUNKS, SRGB_CHUNKS, mud_passes, png_chunks

from baker.app.preview import BACKGROUND, PreviewError, encode_srgb, render_preview
from baker.formats.images import read_image, write_png8

SIZE = 96
VIEWS = 3


@pytest.fixture(scope="module")
def asset(gl, tmp_path_factory):
    from baker.formats.write import write_package
    from baker.package.gather import gather
    from baker.pipeline.bake import bake
    from baker.pipeline.load import load_mesh_arrays
    from baker.pipeline.settings import BakeSettings
    from sim import primitives

    tmp = tmp_path_factory.mktemp("preview")
    pos, faces = primitives.icosphere(2)
    pos = pos * (1 + 0.02 * np.sin(5 * pos[:, :1]))
    res = bake(load_mesh_arrays(pos, faces, name="ball"), passes=mud_passes(),
               settings=BakeSettings(resolution=128, sim_triangles=3000, output_faces=None),
               seed=1)
    ex = write_package(gather(res), tmp / "out", formats=("glb", "gltf", "usdz"))
    return tmp, ex


def _render(src, out, **kw) -> np.ndarray:
    path = render_preview(src, out, **kw)
    assert path == out and out.is_file()
    pixels, attrs = read_image(out)
    assert attrs["bitdepth"] == 8
    assert set(png_chunks(out.read_bytes())) & COLOUR_CHUNKS == SRGB_CHUNKS  # a picture
    return pixels


def _background(img: np.ndarray) -> np.ndarray:
    bg = img[0, 0]
    expected = np.round(encode_srgb(np.array(BACKGROUND)) * 255.0) / 255.0
    assert np.allclose(bg, expected, atol=0.25 / 255.0), (bg, expected)
    return bg


def _model_mask(img: np.ndarray) -> np.ndarray:
    """Pixels that differ from the (constant) background colour."""
    return np.any(img != _background(img), axis=2)


def _luminance(img: np.ndarray) -> np.ndarray:
    return img @ np.array([0.2126, 0.7152, 0.0722])


@pytest.mark.parametrize("fmt", ["glb", "usdz"])
def test_preview_shows_the_lit_model(asset, fmt):
    tmp, ex = asset
    img = _render(ex.assets[fmt], tmp / f"{fmt}.png", size=SIZE, views=VIEWS)
    assert img.shape == (SIZE, SIZE * VIEWS, 3)
    mask = _model_mask(img)
    # the background is one constant colour: the whole frame of every view is background
    assert not mask[[0, -1]].any() and not mask[:, [0, -1]].any()
    lum = _luminance(img)
    for k in range(VIEWS):
        view = mask[:, k * SIZE:(k + 1) * SIZE]
        assert 0.35 < view.mean() < 0.95, f"view {k}: model covers {view.mean():.2f}"
        assert not view[:, [0, -1]].any(), f"view {k}: model touches the edge"
        lit = lum[:, k * SIZE:(k + 1) * SIZE][view]
        assert np.percentile(lit, 95) - np.percentile(lit, 5) > 0.2, "flat shading"


def test_glb_and_usdz_render_alike(asset):
    tmp, ex = asset
    a = _render(ex.assets["glb"], tmp / "a.png", size=64, views=2)
    b = _render(ex.assets["usdz"], tmp / "b.png", size=64, views=2)
    # same mesh, UVs (t flipped back), tangents and textures: at most rounding differences
    assert np.mean(np.abs(a - b)) < 1.0 / 255.0
    assert np.percentile(np.abs(a - b), 99.9) <= 2.0 / 255.0


def test_rerender_gives_identical_bytes(asset):
    tmp, ex = asset
    first = render_preview(ex.assets["glb"], tmp / "r1.png", size=64, views=2).read_bytes()
    second = render_preview(ex.assets["glb"], tmp / "r2.png", size=64, views=2).read_bytes()
    assert first == second


def test_cracks_are_visible(asset):
    """The real maps render darker than the same maps with the cracks painted out."""
    tmp, ex = asset
    src = ex.assets["gltf"].parent
    clean = tmp / "clean"
    shutil.copytree(src, clean)
    mask = read_image(src / "ball_crack_mask.png")[0][..., 0]
    assert (mask > 0.5).mean() > 0.02, "the bake has (almost) no cracks"
    cracked = mask > 0.02
    base = read_image(src / "ball_BaseColor.png")[0]
    base[cracked] = np.median(base[~cracked], axis=0)
    write_png8(clean / "ball_BaseColor.png", base, "sRGB")
    orm = read_image(src / "ball_OcclusionRoughnessMetallic.png")[0]
    orm[..., 0] = 1.0
    orm[cracked, 1] = np.median(orm[~cracked, 1])
    write_png8(clean / "ball_OcclusionRoughnessMetallic.png", orm, "linear")
    flat = np.broadcast_to(np.array([0.5, 0.5, 1.0], np.float32), base.shape)
    write_png8(clean / "ball_Normal.png", flat, "linear")

    real = _render(ex.assets["gltf"], tmp / "real.png", size=SIZE, views=VIEWS)
    smooth = _render(clean / "ball.gltf", tmp / "smooth.png", size=SIZE, views=VIEWS)
    model = _model_mask(real) & _model_mask(smooth)
    assert (_model_mask(real) == _model_mask(smooth)).mean() > 0.99   # same silhouette
    lr, ls = _luminance(real)[model], _luminance(smooth)[model]
    dark = 0.6 * np.median(ls)
    print(f"dark fraction {(lr < dark).mean():.3f} vs {(ls < dark).mean():.3f}, "
          f"mean {lr.mean():.3f} vs {ls.mean():.3f}, max excess {(lr - ls).max():.3f}")
    assert (lr < dark).mean() > 2.0 * (ls < dark).mean() + 0.015
    assert lr.mean() < ls.mean() - 0.01
    assert np.all(lr <= ls + 0.1), "cracks should only darken"  # approx.: same lighting


def test_unreadable_files_raise_preview_error(gl, tmp_path):
    cases = {"junk.glb": b"definitely not a GLB file",
             "junk.gltf": b"{not json",
             "junk.usda": b"#usda 1.0\n(\n this is not usd",
             "junk.usdz": b"PK\x03\x04 broken zip"}
    for name, data in cases.items():
        bad = tmp_path / name
        bad.write_bytes(data)
        with pytest.raises(PreviewError, match=name.replace(".", r"\.")):
            render_preview(bad, tmp_path / "out.png", size=32, views=1)
    txt = tmp_path / "model.obj"
    txt.write_text("v 0 0 0\n")
    with pytest.raises(PreviewError, match=r"model\.obj"):
        render_preview(txt, tmp_path / "out.png")
    with pytest.raises(PreviewError, match=r"missing\.glb"):
        render_preview(tmp_path / "missing.glb", tmp_path / "out.png")
    assert not (tmp_path / "out.png").exists()
    assert issubclass(PreviewError, ValueError)


def test_bad_arguments(asset):
    tmp, ex = asset
    for kw in ({"size": 8}, {"size": 64.0}, {"views": 0}, {"views": True}):
        with pytest.raises(ValueError):
            render_preview(ex.assets["glb"], tmp / "x.png", **kw)
