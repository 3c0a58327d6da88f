"""The baked normal map: the smooth surface's base (no facets of S or L), the whole baked
surface's normal (curl included) in agreement with the height map, and the rotation
that carries S's cracked normals onto the smooth frame (docs/baker.md, "normals and
tangents")."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import egl_or_skip, shared_mesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import distance_transform_edt

from baker.app.api import bake_asset
from baker.pipeline.assembly import rotate_onto
from baker.pipeline.bake import bake
from baker.pipeline.lift import shading_normals
from baker.pipeline.load import load_mesh_arrays
from baker.pipeline.settings import BakeSettings, Pass
from sim import SimParams, UniformShrinkage, primitives

MUD = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]
#: Far from a crack: at least this many texels from any crack texel (the issue's 6 px).
AWAY_PX = 6.0


def tilts_away_from_cracks(result, away: float = AWAY_PX) -> np.ndarray:
    """Tilt (degrees from +Z) of the normal map's texels ≥ ``away`` texels from any crack
    texel and ≥ 2 texels inside the islands (fully covered)."""
    n = result.maps["normal"].values()
    mask = result.maps["crack_mask"].values()[..., 0]
    sel = (distance_transform_edt(mask <= 0) >= away) & (
        distance_transform_edt(result.coverage >= 1.0 - 1e-6) >= 2.0)
    nz = n[..., 2] / np.maximum(np.linalg.norm(n, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(nz[sel], -1.0, 1.0)))


@pytest.mark.parametrize("subdivisions, output_faces", [(3, None), (4, 2000)])
def test_smooth_sphere_bakes_a_flat_normal_map_away_from_cracks(subdivisions, output_faces):
    """An icosphere kept as L (S flat inside L's faces) and one simplified into L (S lifted
    back onto it): away from cracks the map is the smooth surface, tilt p99 ≤ 2° (the
    lifted one was 2.2° with S's own vertex normals as the base)."""
    egl_or_skip()
    pos, faces = primitives.icosphere(subdivisions)
    mesh = load_mesh_arrays(pos, faces, name="sphere")
    s = BakeSettings(resolution=192, sim_triangles=4000, output_faces=output_faces)
    t = tilts_away_from_cracks(bake(mesh, passes=MUD, settings=s, seed=1))
    assert t.size > 500
    assert np.percentile(t, 99) <= 2.0, np.percentile(t, [50, 95, 99])


def test_monkey_bakes_a_flat_normal_map_away_from_cracks():
    """Suzanne (smooth-shaded low poly, 968 triangles) with wood-grain: tilt p99 ≤ 2° away
    from cracks (it was 51° at the issue's settings, 39° at these)."""
    egl_or_skip()
    baked = bake_asset(shared_mesh("monkey.glb"), "wood-grain", seed=1,
                       overrides=["quality=draft", "bake.resolution=192"])
    t = tilts_away_from_cracks(baked.result)
    assert t.size > 1000
    assert np.percentile(t, 99) <= 2.0, np.percentile(t, [50, 95, 99])


def _height_normals(result) -> np.ndarray:
    """(R, R, 3) the tangent-space normal of the height map's surface (central
    differences, OpenGL green up) over a flat single-chart L."""
    R = result.settings.resolution
    h = result.maps["height"].values()[..., 0]
    L = result.L
    p, t = L.positions[L.faces[0]], L.uv[L.atlas_faces[0]]
    dp_duv = np.stack([p[1] - p[0], p[2] - p[0]], 1) @ np.linalg.inv(
        np.stack([t[1] - t[0], t[2] - t[0]], 1))  # (3, 2): ∂p/∂u, ∂p/∂v
    G = np.linalg.pinv(dp_duv.T)  # (3, 2): surface gradient from (∂h/∂u, ∂h/∂v)
    dh_drow, dh_dcol = np.gradient(h)
    grad = (dh_dcol * R)[..., None] * G[:, 0] + (dh_drow * R)[..., None] * G[:, 1]
    T, B = L.frames.tangents[0, :3], L.frames.bitangents[0]
    n = np.stack([-(grad @ T), -(grad @ B), np.ones_like(h)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def test_curled_rims_show_in_the_normal_map_as_the_height_map_says():
    """mud-curled: 2–12 px from cracks the normal map tilts as the finite-difference
    gradient of the height map does (green up), within a degree; plain mud's stays flat
    there (it used to be flat in both: the curl never reached the normal map)."""
    egl_or_skip()
    over = ["quality=draft", "bake.resolution=192"]
    out = {}
    for preset in ("mud", "mud-curled"):
        r = bake_asset(None, preset, seed=1, overrides=over).result
        n = r.maps["normal"].values()
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        d = distance_transform_edt(r.maps["crack_mask"].values()[..., 0] <= 0)
        band = (d >= 3) & (d <= 12) & (r.coverage >= 1.0)
        out[preset] = (n, _height_normals(r), band)
    n, want, band = out["mud-curled"]
    tilt = np.degrees(np.arccos(np.clip(n[band, 2], -1, 1)))
    want_tilt = np.degrees(np.arccos(np.clip(want[band, 2], -1, 1)))
    assert np.median(tilt) > 0.5 and np.median(want_tilt) > 0.5  # the rims do curl
    err = np.degrees(np.arccos(np.clip(np.einsum("id,id->i", n[band], want[band]), -1, 1)))
    assert np.median(err) < 0.5 and np.percentile(err, 90) < 1.5, np.percentile(err, [50, 90])
    for k in (0, 1):  # x and y (green) agree in sign and size
        assert np.corrcoef(n[band, k], want[band, k])[0, 1] > 0.9
    flat, _, band0 = out["mud"]
    assert np.percentile(np.degrees(np.arccos(np.clip(flat[band0, 2], -1, 1))), 99) < 0.5


unit = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=60, deadline=None)
@given(unit, unit, unit)
def test_rotate_onto_is_the_rotation_taking_a_to_b(a, b, v):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    if a @ b < -0.999:
        return  # opposite: no unique smallest rotation (returns b by contract)
    np.testing.assert_allclose(rotate_onto(a, a, b), b, atol=1e-9)
    r = rotate_onto(v, a, b)
    np.testing.assert_allclose(np.linalg.norm(r), np.linalg.norm(v), rtol=1e-9)
    np.testing.assert_allclose(r @ b, v @ a, atol=1e-9)  # angles to the axis kept
    np.testing.assert_allclose(rotate_onto(v, a, a), v, atol=1e-12)


def test_shading_normals_interpolate_the_inputs_vertex_normals():
    """On a sphere mesh, the interpolated normal at a surface point is close to the radial
    direction (much closer than its face's normal), and exactly the vertex normal there."""
    pos, faces = primitives.icosphere(2)
    rng = np.random.default_rng(0)
    f = rng.integers(0, faces.shape[0], 200)
    b = rng.dirichlet([1, 1, 1], 200)
    pts = np.einsum("nk,nkd->nd", b, pos[faces[f]])
    n = shading_normals(pts, pos, faces)
    radial = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    fn = np.cross(pos[faces[f, 1]] - pos[faces[f, 0]], pos[faces[f, 2]] - pos[faces[f, 0]])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    err = np.degrees(np.arccos(np.clip(np.einsum("nd,nd->n", n, radial), -1, 1)))
    err_face = np.degrees(np.arccos(np.clip(np.einsum("nd,nd->n", fn, radial), -1, 1)))
    assert np.median(err) < 0.25 * np.median(err_face)
    at_vertex = shading_normals(pos[:5], pos, faces)
    np.testing.assert_allclose(at_vertex, pos[:5] / np.linalg.norm(pos[:5], axis=1)[:, None],
                               atol=2e-3)
