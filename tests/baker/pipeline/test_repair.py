"""Repairs of broken meshes (baker.pipeline.repair through load_mesh_arrays): a clean
mesh broken on purpose — duplicated, flipped and degenerate faces, non-manifold fans,
triangle soups, any scale from 1e-6 to 1e6 — still loads into an edge-manifold,
consistently oriented surface the simulation accepts, unwraps, and says what was fixed.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from mesh_checks import check_atlas, edge_use

from baker.pipeline.load import InputError, load_mesh_arrays
from baker.pipeline.repair import REPAIR_KINDS, repair
from baker.pipeline.unwrap import unwrap
from sim.mesh import CrackMesh

SPHERE = trimesh.creation.icosphere(1)  # 80 faces, closed, outward
SPHERE_POS = np.asarray(SPHERE.vertices, np.float64)
SPHERE_FACES = np.asarray(SPHERE.faces, np.int64)


def signed_volume(pos: np.ndarray, faces: np.ndarray) -> float:
    p = pos[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def assert_bakeable(m) -> None:
    """The welded surface is what the simulation needs: edge-manifold, oriented."""
    pos, faces = m.surface()
    _, counts = edge_use(faces)
    assert counts.max() <= 2
    CrackMesh(pos, faces)  # edge-manifold, consistently oriented, no zero-area face
    assert set(REPAIR_KINDS) <= set(m.repairs)


@st.composite
def broken_spheres(draw):
    """(positions, faces, what was broken) of an icosphere broken in several ways."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scale = 10.0 ** draw(st.floats(-6, 6))
    pos, faces = SPHERE_POS * scale, SPHERE_FACES.copy()
    M = faces.shape[0]
    flip = rng.random(M) < draw(st.floats(0, 0.5))
    faces[flip] = faces[flip][:, ::-1]
    n_dup = draw(st.integers(0, 10))
    dup = faces[rng.integers(0, M, n_dup)]
    if n_dup and draw(st.booleans()):
        dup = dup[:, ::-1]  # duplicates in the other winding are duplicates too
    n_deg = draw(st.integers(0, 5))
    deg = np.column_stack([rng.integers(0, pos.shape[0], (n_deg, 2))[:, [0, 0, 1]]])
    n_fan = draw(st.integers(0, 3))  # non-manifold fans: extra faces on existing edges
    fan_pos, fan_faces = [], []
    for k in range(n_fan):
        a, b = faces[rng.integers(0, M)][:2]
        mid = 0.5 * (pos[a] + pos[b])  # a fin sticking out of the sphere
        fan_pos.append(mid / np.linalg.norm(mid) * scale * (1.5 + rng.random()))
        fan_faces.append([a, b, pos.shape[0] + k])
    pos = np.concatenate([pos] + ([np.array(fan_pos)] if fan_pos else []))
    faces = np.concatenate([faces, dup, deg.reshape(-1, 3)]
                           + ([np.array(fan_faces)] if fan_faces else [])).astype(np.int64)
    order = rng.permutation(faces.shape[0])
    faces = faces[order]
    soup = draw(st.booleans())  # an unindexed primitive: every corner its own vertex
    if soup:
        pos, faces = pos[faces].reshape(-1, 3), np.arange(faces.size).reshape(-1, 3)
    return pos, faces, {"flipped": int(flip.sum()), "dup": n_dup, "deg": n_deg,
                        "fans": n_fan, "soup": soup, "scale": scale}


@settings(max_examples=40, deadline=None)
@given(broken_spheres())
def test_broken_meshes_are_repaired_and_reported(case):
    pos, faces, broken = case
    m = load_mesh_arrays(pos, faces, name="broken")
    assert_bakeable(m)
    r = m.repairs
    assert r["duplicate_faces"] >= broken["dup"] and r["degenerate_faces"] >= broken["deg"]
    if broken["soup"]:
        assert r["welded_vertices"] > 0
    if broken["fans"]:
        assert r["non_manifold_edges"] >= 1
    # the sphere itself comes back closed, outward and whole, however it was flipped
    sphere = np.linalg.norm(m.positions, axis=1) < 1.001 * broken["scale"]
    body = sphere[m.faces].all(axis=1)
    assert body.sum() == SPHERE_FACES.shape[0]
    sp, sf = m.surface()
    vol = signed_volume(sp / broken["scale"], sf[body])
    assert vol == pytest.approx(signed_volume(SPHERE_POS, SPHERE_FACES), rel=1e-6)
    if broken["flipped"] and not broken["fans"]:
        # a duplicate in the other winding may be the copy kept, so each one can take a
        # flipped face out of the count (found by hypothesis: 39 flipped, 1 duplicate → 38)
        least = min(broken["flipped"], 80 - broken["flipped"]) - broken["dup"]
        assert r["flipped_faces"] >= least


@settings(max_examples=6, deadline=None)
@given(broken_spheres())
def test_broken_meshes_unwrap(case):
    """Load + repair + unwrap (a full bake per example would be too slow; the shared
    meshes bake in test_corpus.py): every face gets a chart with texels."""
    pos, faces, _ = case
    m = load_mesh_arrays(pos, faces, name="broken")
    sp, sf = m.surface()
    check_atlas(unwrap(sp, sf, resolution=64), sp, sf)


def test_repairs_of_known_breaks():
    """Exact counts on small cases: a bowtie, a four-face edge, a Möbius strip."""
    # two triangles meeting at one vertex only (a bowtie): that vertex is split
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    r = repair(pos, np.array([[0, 1, 2], [0, 3, 4]]))
    assert r.repairs["split_vertices"] == 1 and r.positions.shape[0] == 6
    # four faces on one edge: the edge is cut, each face keeps its own copy
    pos = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]],
                   float)
    r = repair(pos, np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]]))
    assert r.repairs["non_manifold_edges"] == 1 and r.repairs["split_vertices"] == 6
    _, counts = edge_use(r.faces)
    assert counts.max() == 1
    # a Möbius strip cannot be oriented: one edge is cut
    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    for_w = [np.column_stack([(1 + w * np.cos(t / 2)) * np.cos(t),
                              (1 + w * np.cos(t / 2)) * np.sin(t), w * np.sin(t / 2)])
             for w in (-0.3, 0.3)]
    pos = np.concatenate(for_w)
    i = np.arange(n)
    j = (i + 1) % n
    # the strip joins its last column to the first with the sides swapped
    top_j = np.where(j == 0, j, j + n)
    bot_j = np.where(j == 0, j + n, j)
    faces = np.concatenate([np.column_stack([i, bot_j, i + n]),
                            np.column_stack([i + n, bot_j, top_j])])
    m = load_mesh_arrays(pos, faces, name="moebius")
    assert m.repairs["non_manifold_edges"] >= 1
    assert_bakeable(m)


def test_seams_and_materials_survive_repair():
    """Welding never merges vertices whose uv differ; a dropped face takes its material
    entry with it; the surface closes the seam."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    uv = np.array([[0, 0], [0.5, 0], [0, 0.5], [0.6, 0], [0, 0.6], [1, 1]])
    m = load_mesh_arrays(pos, [[0, 1, 2], [3, 5, 4], [0, 1, 2]], uv=uv)
    assert m.n_vertices == 6 and m.repairs["duplicate_faces"] == 1
    sp, sf = m.surface()
    assert sp.shape[0] == 4
    np.testing.assert_array_equal(m.face_material, [-1, -1])
    np.testing.assert_allclose(m.material_uv, m.uv)


@pytest.mark.parametrize("bad, match", [
    (np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), "every face is degenerate"),
    (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]], float), "NaN or infinite"),
])
def test_what_cannot_be_baked_is_refused_in_one_line(bad, match):
    with pytest.raises(InputError, match=match) as info:
        load_mesh_arrays(bad, [[0, 1, 2]], name="bad")
    assert "\n" not in str(info.value) and "expected" in str(info.value)
