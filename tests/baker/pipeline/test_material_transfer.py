"""The input's own material transferred into the new atlas (baker.pipeline.material_transfer):
texture through the input's UVs or factor per material, roughness/metallic where given,
the preset's values elsewhere or on request (``preset_colors``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import egl_or_skip, shared_mesh
from scipy.spatial import cKDTree

from baker.app.api import bake_asset, package_asset
from baker.package.material import MaterialColors, _to_linear
from baker.pipeline.bake import bake
from baker.pipeline.load import InputMaterial, load_mesh_arrays
from baker.pipeline.material_transfer import srgb_to_linear, texel_surface_points
from baker.pipeline.settings import BakeSettings, Pass
from sim import SimParams, UniformShrinkage, primitives

MUD = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]


def ramp_texture(n: int = 32) -> np.ndarray:
    """(n, n, 3) sRGB image: red grows to the right, green downward, blue constant."""
    c = (np.arange(n) + 0.5) / n
    img = np.zeros((n, n, 3), np.float32)
    img[..., 0] = c[None, :]
    img[..., 1] = c[:, None]
    img[..., 2] = 0.25
    return img


def textured_plane(cells: int = 12, jitter: float = 0.0):
    """A unit plane whose input UVs are (x + ½, ½ − y) onto :func:`ramp_texture`."""
    pos, faces = primitives.plane(cells, jitter=jitter)
    mesh = load_mesh_arrays(pos, faces, name="plane")
    uv = np.column_stack([mesh.positions[:, 0] + 0.5, 0.5 - mesh.positions[:, 1]])
    mat = InputMaterial("ramp", (1.0, 1.0, 1.0, 1.0), ramp_texture(), metallic=0.3,
                        roughness=0.4)
    return dataclasses.replace(mesh, materials=(mat,),
                               face_material=np.zeros(mesh.n_faces, np.int64),
                               material_uv=uv)


def _expected(result):
    """Linear colour the input's ramp has at each covered texel's surface point: at the
    point's input UV (u, v) = (x + ½, ½ − y) the bilinear ramp is (u, v, ¼) in sRGB
    (exact between the first and last texel centres; texels outside are left out)."""
    n = ramp_texture().shape[0]
    pts, _, covered = texel_surface_points(result.L, result.settings.resolution)
    u, v = pts[..., 0] + 0.5, 0.5 - pts[..., 1]
    inner = covered & (np.minimum(u, v) > 0.5 / n) & (np.maximum(u, v) < 1 - 0.5 / n)
    want = np.stack([u, v, np.full_like(u, 0.25)], axis=-1)[inner]
    return inner, srgb_to_linear(want)


@pytest.mark.parametrize("output_faces", [None, 60])
def test_texture_is_transferred_through_the_inputs_uvs(output_faces):
    """Kept and simplified L: every covered texel holds the input texture's colour at
    its own surface point (bilinear, sRGB decoded), and the material's roughness and
    metallic."""
    egl_or_skip()
    mesh = textured_plane(jitter=0.2)
    s = BakeSettings(resolution=96, sim_triangles=600, output_faces=output_faces)
    r = bake(mesh, passes=MUD, settings=s, seed=1)
    covered, want = _expected(r)
    got = r.material.base_color[covered]
    assert covered.sum() > 0.3 * 96 * 96
    np.testing.assert_array_equal(r.material.has_color[covered], 1.0)
    assert np.percentile(np.abs(got - want).max(axis=1), 99) < 0.01
    np.testing.assert_allclose(r.material.roughness[covered], 0.4, atol=1e-6)
    np.testing.assert_allclose(r.material.metallic[covered], 0.3, atol=1e-6)


def test_factors_per_material_and_preset_where_the_input_has_none():
    """No UVs: each face's material factor; faces with no material (−1) and texels beyond
    the padding take the preset's colour; the crack colour is composed over both."""
    egl_or_skip()
    pos, faces = primitives.plane(12, jitter=0.0)
    mesh = load_mesh_arrays(pos, faces, name="halves")
    cen = mesh.positions[mesh.faces].mean(axis=1)
    fm = np.where(cen[:, 0] < -0.2, 0, np.where(cen[:, 0] > 0.2, 1, -1)).astype(np.int64)
    red = InputMaterial("red", (0.8, 0.05, 0.05, 1.0), None, roughness=0.2)
    green = InputMaterial("green", (0.05, 0.7, 0.05, 1.0), None)
    mesh = dataclasses.replace(mesh, materials=(red, green), face_material=fm)
    s = BakeSettings(resolution=96, sim_triangles=600, output_faces=None)
    r = bake(mesh, passes=MUD, settings=s, seed=1)
    pts, _, covered = texel_surface_points(r.L, 96)
    x = pts[..., 0]
    colors = MaterialColors()
    bc = package_asset_like(r, colors)
    mask = r.maps["crack_mask"].values()[..., 0]
    clean = covered & (mask == 0)
    lin = _to_linear(bc)
    for sel, want in ((x < -0.25, red.base_color_factor[:3]),
                      (x > 0.25, green.base_color_factor[:3]),
                      ((x > -0.15) & (x < 0.15), _to_linear(colors.surface))):
        np.testing.assert_allclose(lin[clean & sel], np.tile(want, ((clean & sel).sum(), 1)),
                                   atol=0.01)
    # roughness from the red material only; the green one says nothing: the preset's
    from baker.package.material import compose_orm
    orm = compose_orm(np.ones((96, 96)), mask, colors, r.material)
    np.testing.assert_allclose(orm[clean & (x < -0.25), 1], 0.2, atol=1e-6)
    np.testing.assert_allclose(orm[clean & (x > 0.25), 1], colors.roughness_surface, atol=1e-6)
    # fully cracked texels show the crack colour, whatever the input's colour
    full = covered & (mask >= 1.0)
    assert full.sum() > 10
    np.testing.assert_allclose(lin[full], np.tile(_to_linear(colors.crack), (full.sum(), 1)),
                               atol=0.01)


def package_asset_like(result, colors):
    from baker.package.material import compose_base_color

    return compose_base_color(result.maps["crack_mask"].values()[..., 0], colors,
                              None, result.material).astype(np.float64)


def test_fuze_keeps_its_label_and_preset_colors_turns_it_off():
    """The fuze bottle baked without keep_uvs: its base colour is made of the label's
    colours (every clean texel's colour lies within a few levels of a colour of the label
    image), varied like it, and far from the preset's flat colour; with
    ``bake.preset_colors`` it is the preset's colour."""
    egl_or_skip()
    path = shared_mesh("fuze.obj")
    over = ["quality=draft", "bake.resolution=128"]
    baked = bake_asset(path, "mud", seed=1, overrides=over)
    pkg = package_asset(baked)
    bc = pkg.maps.base_color.pixels[..., :3].astype(np.float64)
    mask = baked.result.maps["crack_mask"].values()[..., 0]
    _, _, covered = texel_surface_points(baked.result.L, 128)
    from scipy.ndimage import binary_erosion

    clean = binary_erosion(covered, iterations=2) & (mask == 0)
    assert clean.sum() > 1000
    from baker.formats.images import read_image

    label = read_image(path.parent / "fuze uv.jpg")[0][..., :3].reshape(-1, 3)
    dist, _ = cKDTree(label[::7]).query(bc[clean])
    assert np.percentile(dist, 95) < 0.06, np.percentile(dist, [50, 95])
    preset = np.asarray(baked.preset.colors.surface)
    assert np.median(np.abs(bc[clean] - preset).max(axis=1)) > 0.15
    assert bc[clean].std(axis=0).mean() > 0.08  # the label's variety, not one colour
    plain = package_asset(bake_asset(path, "mud", seed=1,
                                     overrides=over + ["bake.preset_colors=true"]))
    pc = plain.maps.base_color.pixels[..., :3].astype(np.float64)
    np.testing.assert_allclose(pc[clean], np.tile(preset, (clean.sum(), 1)), atol=1.5 / 255)
