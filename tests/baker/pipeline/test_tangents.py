"""The absolute sign of the tangent basis (baker.pipeline.tangents; docs/conventions.md,
"tangent basis" and "normal green channel"): T along +u, B along −v (image up),
w = sign((N × T) · B), pinned on known quads and mirrored islands, and on a real bake whose
normal map must tilt the way its own height map slopes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import normal_height_agreement
from hypothesis import given, settings
from hypothesis import strategies as st

from baker.pipeline.tangents import tangent_frames

#: A unit quad in the z = 0 plane, two triangles wound counter-clockwise seen from +z.
QUAD = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]])
#: glTF UVs of the quad: u = x + ½ (right), v = ½ − y (down the image).
GLTF_UV = np.column_stack([QUAD[:, 0] + 0.5, 0.5 - QUAD[:, 1]])


U, V = GLTF_UV[:, 0], GLTF_UV[:, 1]


@pytest.mark.parametrize("uv, T, B, w", [
    (GLTF_UV, [1, 0, 0], [0, 1, 0], 1.0),                             # as glTF maps it
    (np.column_stack([1 - U, V]), [-1, 0, 0], [0, 1, 0], -1.0),       # u mirrored
    (np.column_stack([U, 1 - V]), [1, 0, 0], [0, -1, 0], -1.0),       # v mirrored
    (np.column_stack([V, U]), [0, -1, 0], [-1, 0, 0], -1.0),          # transposed
    (np.column_stack([V, 1 - U]), [0, -1, 0], [1, 0, 0], 1.0),        # rotated a quarter turn
], ids=["gltf", "u-mirrored", "v-mirrored", "transposed", "rotated"])
def test_frames_of_a_plus_z_quad(uv, T, B, w):
    fr = tangent_frames(QUAD, QUAD_FACES, uv)
    np.testing.assert_allclose(fr.normals, np.tile([0, 0, 1.0], (4, 1)), atol=1e-12)
    np.testing.assert_allclose(fr.tangents[:, :3], np.tile(T, (4, 1)), atol=1e-12)
    np.testing.assert_allclose(fr.bitangents, np.tile(B, (4, 1)), atol=1e-12)
    np.testing.assert_array_equal(fr.tangents[:, 3], w)
    # the exporters' bitangent, cross(N, T)·w (glTF TANGENT, USD tangentSigns), is the same
    np.testing.assert_allclose(np.cross(fr.normals, fr.tangents[:, :3]) * fr.tangents[:, 3:],
                               fr.bitangents, atol=1e-12)


def test_a_mirrored_island_beside_a_plain_one():
    """Two quads sharing no vertex, the second with u mirrored (a mirrored UV island):
    w = +1 on the first, −1 on the second, B = +y on both."""
    pos = np.concatenate([QUAD, QUAD + [1.0, 0.0, 0.0]])
    faces = np.concatenate([QUAD_FACES, QUAD_FACES + 4])
    uv = np.concatenate([np.column_stack([0.5 * U, V]), np.column_stack([1.0 - 0.5 * U, V])])
    fr = tangent_frames(pos, faces, uv)
    np.testing.assert_array_equal(fr.tangents[:, 3], [1, 1, 1, 1, -1, -1, -1, -1])
    np.testing.assert_allclose(fr.tangents[:4, :3], np.tile([1, 0, 0], (4, 1)), atol=1e-12)
    np.testing.assert_allclose(fr.tangents[4:, :3], np.tile([-1, 0, 0], (4, 1)), atol=1e-12)
    np.testing.assert_allclose(fr.bitangents, np.tile([0, 1, 0], (8, 1)), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(0.3, 3.0), st.floats(0.3, 3.0), st.booleans(),
       st.floats(-np.pi, np.pi), st.floats(0.0, 1.0))
def test_frames_follow_the_uv_gradients(angle, su, sv, mirror, tilt, bend):
    """Any affine UV map of a bent, tilted grid: at every face corner T points along ∂P/∂u
    and B = N × T · w has a positive component along ∂P/∂(−v) (they are not parallel
    where the map shears), and w says whether the map is mirrored."""
    n = 6
    s = np.linspace(-0.5, 0.5, n + 1)
    X, Y = np.meshgrid(s, s)
    x, y = X.ravel(), Y.ravel()
    pos = np.column_stack([x, y, 0.3 * bend * x * x])
    c, d = np.cos(tilt), np.sin(tilt)
    pos = pos @ np.array([[1, 0, 0], [0, c, -d], [0, d, c]]).T
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, cc, dd = (idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(),
                    idx[1:, :-1].ravel())
    faces = np.concatenate([np.column_stack([a, b, cc]), np.column_stack([a, cc, dd])])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    A = rot @ np.diag([su, -sv if mirror else sv])
    uv = np.column_stack([x, y]) @ A.T
    fr = tangent_frames(pos, faces, uv)
    # per face: ∂P/∂u and ∂P/∂(−v) from its edges and UV edges
    p, t = pos[faces], uv[faces]
    E = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=1)             # (M, 2, 3)
    D = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=1)             # (M, 2, 2)
    D[:, :, 1] *= -1.0                                                        # (u, −v)
    G = np.linalg.solve(D, E)                                                 # rows ∂P/∂u, ∂P/∂(−v)
    for k in range(3):
        T, B = fr.tangents[faces[:, k], :3], fr.bitangents[faces[:, k]]
        cos_t = np.einsum("ij,ij->i", T, G[:, 0]) / np.linalg.norm(G[:, 0], axis=1)
        cos_b = np.einsum("ij,ij->i", B, G[:, 1]) / np.linalg.norm(G[:, 1], axis=1)
        assert cos_t.min() > 0.9 and cos_b.min() > 0.0, (cos_t.min(), cos_b.min())
    # glTF UVs of this grid have v down the image: det(A) > 0 is a mirror of that
    np.testing.assert_array_equal(fr.tangents[:, 3], -1.0 if np.linalg.det(A) > 0 else 1.0)


def test_the_baked_normal_map_tilts_down_the_height_slopes(tile_bake):
    """End to end through the rasteriser: on the cracked tile the normal map's red and
    green follow −∂h/∂x and −∂h/∂y of the bake's own height map (x right, y up the image,
    OpenGL); a flipped bitangent (or green) makes the green anti-correlated."""
    normal = tile_bake.maps["normal"].texels
    height = tile_bake.maps["height"].values()[..., 0]
    r_x, r_y = normal_height_agreement(normal, height, tile_bake.coverage > 0.999)
    assert r_x > 0.3 and r_y > 0.3, (r_x, r_y)     # ≈ 0.56 and 0.52 measured
