"""Geometry front half of the baker: load → simplify → unwrap, and the refinement S of L.

Real meshes come from ../shared/meshes (see its README); tests that need them skip when
that folder is absent (a fresh clone).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from baker import refine as refine_mod
from baker import unwrap as unwrap_mod
from baker.load import InputError, load_mesh, load_mesh_arrays
from baker.refine import closest_point_on_triangles, closest_points, lift, refine
from baker.simplify import simplify
from baker.unwrap import UnwrapError, unwrap, uv_overlaps
from sim.invariants import validate
from sim.mesh import CrackMesh
from sim.primitives import icosphere

MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"


@pytest.fixture(scope="module")
def meshes() -> Path:
    if not MESHES.is_dir():
        pytest.skip(f"test meshes not found at {MESHES} (../shared/meshes is not in a fresh clone)")
    return MESHES


# ----------------------------------------------------------------------------- helpers
def edge_use(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) and how many faces use each."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def is_watertight_oriented(faces: np.ndarray) -> bool:
    """Every edge in exactly two faces, traversed in opposite directions."""
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, counts = edge_use(faces)
    return bool(np.all(counts == 2) and np.unique(he, axis=0).shape[0] == he.shape[0])


def min_angles(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M,) smallest interior angle of each triangle, degrees."""
    t = pos[faces]
    out = []
    for i in range(3):
        u = t[:, (i + 1) % 3] - t[:, i]
        v = t[:, (i + 2) % 3] - t[:, i]
        c = (u * v).sum(1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        out.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return np.min(out, axis=0)


def edge_lengths(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos[faces] - pos[faces[:, [1, 2, 0]]], axis=2).ravel()


def total_area(pos: np.ndarray, faces: np.ndarray) -> float:
    p = pos[faces]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def raster_charts(atlas) -> np.ndarray:
    """(R, R) chart id of the face whose UV triangle strictly contains each texel centre,
    −1 for empty; asserts that no texel centre lies inside two triangles (overlap)."""
    R = atlas.resolution
    img = -np.ones((R, R), np.int64)
    tri = atlas.uv[atlas.faces] * R  # texel coordinates (x = column, y = row)
    for f in range(tri.shape[0]):
        t = tri[f]
        x0, y0 = np.floor(t.min(axis=0) - 0.5).astype(int)
        x1, y1 = np.ceil(t.max(axis=0) + 0.5).astype(int)
        xs, ys = np.meshgrid(np.arange(max(x0, 0), min(x1, R)) + 0.5,
                             np.arange(max(y0, 0), min(y1, R)) + 0.5)
        pts = np.stack([xs.ravel(), ys.ravel()], axis=1)
        area2 = (t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) \
            - (t[1, 1] - t[0, 1]) * (t[2, 0] - t[0, 0])
        inside = np.ones(pts.shape[0], bool)
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            ef = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
            ef = ef * np.sign(area2)
            inside &= ef > 1e-9 * abs(area2)
        px = (pts[inside] - 0.5).astype(int)
        prev = img[px[:, 1], px[:, 0]]
        assert np.all(prev < 0), f"face {f}'s UV triangle overlaps another face"
        img[px[:, 1], px[:, 0]] = atlas.face_chart[f]
    return img


def check_atlas(atlas, positions: np.ndarray, faces: np.ndarray) -> None:
    """uv in [0, 1], faces preserved, UV triangles non-degenerate, charts disjoint and
    separated by ≥ padding − 1 texels."""
    from scipy.spatial import cKDTree

    assert atlas.uv.dtype == np.float64 and atlas.uv.shape == (atlas.vmapping.size, 2)
    assert atlas.uv.min() >= 0.0 and atlas.uv.max() <= 1.0
    np.testing.assert_array_equal(atlas.vmapping[atlas.faces], faces)
    t = atlas.uv[atlas.faces] * atlas.resolution
    a2 = (t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1]) \
        - (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 0] - t[:, 0, 0])
    assert np.abs(a2).min() > 1e-6, "a face has a degenerate UV triangle"
    assert atlas.charts == atlas.face_chart.max() + 1 and 0 < atlas.utilization <= 1
    assert atlas.overlapping_faces == 0
    assert not uv_overlaps(atlas.uv, atlas.faces, atlas.resolution).any()
    img = raster_charts(atlas)
    ys, xs = np.nonzero(img >= 0)
    lab = img[ys, xs]
    pts = np.stack([xs, ys], axis=1).astype(float)
    assert set(np.unique(lab)) == set(range(atlas.charts)), "a chart covers no texel centre"
    for c in range(atlas.charts):
        other = cKDTree(pts[lab != c])
        d, _ = other.query(pts[lab == c])
        assert d.min() >= atlas.padding_px - 1, \
            f"chart {c} is {d.min():.2f} texels from another (padding {atlas.padding_px})"


# ----------------------------------------------------------------------------- load
def test_teapot_stl_soup_is_welded(meshes):
    m = load_mesh(meshes / "teapot.stl")
    assert m.n_faces == 894
    assert m.n_vertices < 3 * m.n_faces / 4  # a soup has 3 × faces vertices
    assert m.repairs["welded_vertices"] == 3 * 894 - m.n_vertices
    assert np.unique(m.positions, axis=0).shape[0] == m.n_vertices
    assert m.positions.dtype == np.float64 and m.faces.dtype == np.int64
    assert m.uv is None and m.name == "teapot" and m.source == meshes / "teapot.stl"
    CrackMesh(m.positions, m.faces)  # edge-manifold, consistently oriented


def test_fuze_obj_keeps_uvs_and_texture_with_a_space(meshes):
    m = load_mesh(meshes / "fuze.obj")
    assert m.n_faces == 1000
    assert m.uv is not None and m.uv.shape == (m.n_vertices, 2) and m.uv.dtype == np.float64
    assert 0.0 <= m.uv.min() and m.uv.max() <= 1.0
    assert isinstance(m.base_color_texture, Path)
    assert m.base_color_texture.name == "fuze uv.jpg" and m.base_color_texture.is_file()
    # UV seams survive welding: some positions carry several vertices
    assert np.unique(m.positions, axis=0).shape[0] < m.n_vertices
    # glTF convention: v is flipped from the file's (OBJ, v up)
    raw = trimesh.load(str(meshes / "fuze.obj"), process=False)
    np.testing.assert_allclose(np.sort(m.uv[:, 1]), np.sort(1.0 - raw.visual.uv[:, 1]))


def test_box_textured_glb(meshes):
    m = load_mesh(meshes / "BoxTextured.glb")
    assert m.n_faces == 12 and m.uv is not None
    tex = m.base_color_texture
    assert isinstance(tex, np.ndarray) and tex.dtype == np.uint8 and tex.ndim == 3
    # The file has 24 vertices (4 per side); 3 pairs agree in position AND uv (the strip
    # layout makes those cube edges UV-continuous) and are welded: 21 remain, 8 corners.
    assert m.n_vertices == 24 - m.repairs["welded_vertices"] == 21
    assert np.unique(m.positions, axis=0).shape[0] == 8
    key = np.column_stack([m.positions, m.uv])
    assert np.unique(key, axis=0).shape[0] == m.n_vertices  # no (position, uv) pair lost
    raw = trimesh.load_scene(str(meshes / "BoxTextured.glb"), process=False)
    g = next(iter(raw.geometry.values()))
    assert g.vertices.shape[0] == 24
    # node transform applied: the file's root node rotates the box (y ↔ z)
    T, _ = raw.graph[raw.graph.nodes_geometry[0]]
    moved = g.vertices @ np.asarray(T)[:3, :3].T
    assert {tuple(r) for r in np.round(moved, 9)} == {tuple(r) for r in np.round(m.positions, 9)}


def test_monkey_fandisk_rabbit_load(meshes):
    monkey = load_mesh(meshes / "monkey.glb")
    assert monkey.n_faces == 968 and monkey.uv is None
    assert monkey.repairs["welded_vertices"] > 0
    fandisk = load_mesh(meshes / "fandisk.obj")
    assert fandisk.n_faces == 5750 and is_watertight_oriented(fandisk.faces)
    rabbit = load_mesh(meshes / "rabbit.obj")
    assert rabbit.n_faces == 1252 and rabbit.base_color_texture is None
    # the file's "open" edges are unwelded duplicate vertices: welded, the rabbit is closed
    assert rabbit.repairs["welded_vertices"] == 88 and is_watertight_oriented(rabbit.faces)
    teapot = load_mesh(meshes / "teapot.stl")
    _, counts = edge_use(teapot.faces)
    assert np.any(counts == 1) and counts.max() == 2  # open boundaries, manifold
    parts = load_mesh(meshes / "monkey.glb", flatten=False)
    assert isinstance(parts, list) and sum(p.n_faces for p in parts) == 968


@pytest.mark.parametrize("name, content", [
    ("empty.obj", b""),
    ("garbage.obj", bytes(range(256)) * 3),
    ("garbage.stl", bytes(range(7, 256)) * 3),
    ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"),
    ("mesh.xyz", b"0 0 0\n"),
])
def test_bad_files_raise_input_error_naming_the_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_mesh(path)
    assert str(path) in str(info.value) and "expected" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_mesh(tmp_path / "nope.obj")
    folder = tmp_path / "a folder.obj"
    folder.mkdir()
    with pytest.raises(InputError, match="not a regular file"):
        load_mesh(folder)


@pytest.mark.parametrize("suffix", [".ply", ".off", ".stl", ".obj"])
def test_formats_round_trip(tmp_path, suffix):
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    path = tmp_path / f"box{suffix}"
    box.export(str(path))
    m = load_mesh(path)
    assert m.n_faces == 12 and m.n_vertices == 8 and is_watertight_oriented(m.faces)
    assert trimesh.Trimesh(m.positions, m.faces, process=False).volume == pytest.approx(6.0)


def test_scene_transforms_and_mirroring(tmp_path):
    box = trimesh.creation.box()
    scene = trimesh.Scene()
    shift = np.eye(4)
    shift[:3, 3] = [10.0, 0.0, 0.0]
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = [-10.0, 0.0, 0.0]
    scene.add_geometry(box, node_name="a", geom_name="box", transform=shift)
    scene.add_geometry(box, node_name="b", geom_name="box", transform=mirror)
    path = tmp_path / "two boxes.glb"
    scene.export(str(path))
    parts = load_mesh(path, flatten=False)
    assert len(parts) == 2
    for p in parts:
        vol = trimesh.Trimesh(p.positions, p.faces, process=False).volume
        assert vol == pytest.approx(1.0)  # outward winding kept under the mirror
    flat = load_mesh(path)
    assert flat.n_faces == 24 and flat.name == "two boxes"
    np.testing.assert_allclose(flat.positions[:, 0].min(), -10.5)
    np.testing.assert_allclose(flat.positions[:, 0].max(), 10.5)


def test_load_mesh_arrays_repairs():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0],
                    [5, 5, 5]], float)
    faces = np.array([[0, 1, 2], [3, 5, 4], [0, 1, 2], [2, 1, 0], [0, 0, 1]])
    m = load_mesh_arrays(pos, faces, name="quad")
    assert m.n_vertices == 4 and m.n_faces == 2 and m.source is None
    assert m.repairs == {"welded_vertices": 2, "degenerate_faces": 1, "duplicate_faces": 2,
                         "unused_vertices": 1}
    # with UVs, vertices that share a position but not a uv stay apart (a seam)
    uv = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0], [0, 1], [1, 1], [0, 0]], float)
    m = load_mesh_arrays(pos, faces[:2], uv=uv)
    assert m.n_vertices == 5 and m.repairs["welded_vertices"] == 1
    with pytest.raises(InputError, match="positions"):
        load_mesh_arrays(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(InputError, match=r"indices in \[0, 3\)"):
        load_mesh_arrays(np.eye(3), [[0, 1, 3]])
    with pytest.raises(InputError, match="finite"):
        load_mesh_arrays([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]], [[0, 1, 2]])


# ----------------------------------------------------------------------------- simplify
def test_simplify_fandisk(meshes):
    m = load_mesh(meshes / "fandisk.obj")
    p1, f1 = simplify(m.positions, m.faces, target_faces=1000)
    p2, f2 = simplify(m.positions, m.faces, target_faces=1000)
    np.testing.assert_array_equal(p1, p2)  # deterministic
    np.testing.assert_array_equal(f1, f2)
    assert p1.dtype == np.float64 and f1.dtype == np.int64
    assert 900 <= f1.shape[0] <= 1100
    assert np.unique(f1).size == p1.shape[0]  # no unused vertices
    assert np.all(min_angles(p1, f1) > 0)  # no degenerate faces
    _, f3 = simplify(m.positions, m.faces, ratio=0.5)
    assert abs(f3.shape[0] - 2875) <= 100
    p4, f4 = simplify(m.positions, m.faces, target_faces=10_000)  # already small enough
    np.testing.assert_array_equal(p4, m.positions)
    np.testing.assert_array_equal(f4, m.faces)


def test_simplify_arguments():
    p, f = icosphere(2)
    for kw in ({}, {"target_faces": 100, "ratio": 0.5}, {"ratio": 0.0}, {"ratio": 1.5},
               {"target_faces": 2}, {"target_faces": 10.5}):
        with pytest.raises(ValueError):
            simplify(p, f, **kw)
    _, f2 = simplify(p, f, target_faces=80)
    assert 60 <= f2.shape[0] <= 100


# ----------------------------------------------------------------------------- unwrap
def test_unwrap_cube_and_uv_sphere():
    box = trimesh.creation.box()
    a = unwrap(box.vertices, box.faces, resolution=256, padding_px=4)
    check_atlas(a, box.vertices, box.faces)
    assert a.charts >= 1 and not a.jittered and a.resolution == 256 and a.padding_px == 4
    b = unwrap(box.vertices, box.faces, resolution=256, padding_px=4)
    for name in ("vmapping", "faces", "uv", "face_chart"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))  # deterministic
    sphere = trimesh.creation.uv_sphere(count=[16, 16])
    s = unwrap(sphere.vertices, sphere.faces, resolution=512)
    assert s.padding_px == 2  # default max(2, 512 // 256)
    check_atlas(s, sphere.vertices, sphere.faces)


def test_unwrap_icosphere():
    p, f = icosphere(2)  # perfectly symmetric: has crashed xatlas (the retry may run)
    a = unwrap(p, f, resolution=512, padding_px=3)
    check_atlas(a, p, f)


def test_unwrap_real_meshes(meshes):
    # monkey: xatlas's default ChartOptions fold a chart over itself; the fallback fixes it
    monkey = load_mesh(meshes / "monkey.glb")
    a = unwrap(monkey.positions, monkey.faces, resolution=512)
    assert a.chart_options != {}
    check_atlas(a, monkey.positions, monkey.faces)
    # fuze: already split along its UV seams; xatlas's charts span the split vertices
    fuze = load_mesh(meshes / "fuze.obj")
    a = unwrap(fuze.positions, fuze.faces, resolution=512)
    assert a.utilization > 0.3  # the density search fills the page
    check_atlas(a, fuze.positions, fuze.faces)


def test_uv_overlaps_kernel():
    uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.2, 0.2], [0.6, 0.2], [0.2, 0.6],
                   [2, 0], [3, 0], [2, 1]], float) / 4
    faces = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6], [7, 8, 9], [1, 7, 3]])
    flags = uv_overlaps(uv, faces, 64)
    # 0 contains 2; 1 and 4 share edges with others only; 3 touches 4 at a corner
    np.testing.assert_array_equal(flags, [True, False, True, False, False])
    assert not uv_overlaps(uv, faces[[0, 1, 3, 4]], 64).any()


def test_unwrap_timeout_and_limits():
    p, f = icosphere(3)
    with pytest.raises(UnwrapError, match="timeout_s"):
        unwrap(p, f, timeout_s=1e-3)
    with pytest.raises(ValueError, match="simplify first"):
        unwrap(p, f, max_faces=1000)
    with pytest.raises(ValueError, match="padding_px"):
        unwrap(p, f, resolution=64, padding_px=40)
    with pytest.raises(ValueError, match="degenerate"):
        unwrap([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])


def test_unwrap_crash_is_retried_with_jitter(monkeypatch):
    p, f = icosphere(1)
    calls = []
    real = unwrap_mod._run_child

    def flaky(pos, *args):
        calls.append(pos.copy())
        if len(calls) == 1:
            return None, "killed by signal 11"
        return real(pos, *args)

    monkeypatch.setattr(unwrap_mod, "_run_child", flaky)
    a = unwrap(p, f, resolution=128)
    assert a.jittered and len(calls) == 2
    np.testing.assert_array_equal(calls[0], p)
    moved = np.abs(calls[1] - p).max()
    assert 0 < moved <= unwrap_mod.JITTER * np.ptp(p, axis=0).max()
    np.testing.assert_array_equal(calls[1], unwrap_mod.jitter(p))  # seeded
    check_atlas(a, p, f)


def test_unwrap_real_crash_of_the_child_gives_unwrap_error(monkeypatch):
    crash = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"
    monkeypatch.setattr(unwrap_mod, "_child_command", lambda: [sys.executable, "-c", crash])
    p, f = icosphere(1)
    with pytest.raises(UnwrapError, match="crashed.*again after jittering"):
        unwrap(p, f, resolution=128)


# ----------------------------------------------------------------------------- refine
def check_refinement(Lp, Lf, r, target):
    """Conforming, bounded edges, bounded angles, area kept, exact barycentrics."""
    assert r.faces.dtype == np.int64 and r.face_param.shape == (r.faces.shape[0],)
    assert edge_lengths(r.positions, r.faces).max() <= target * (1 + 1e-12)
    # Rosenberg & Stenger: each S face keeps ≥ half its L face's smallest angle
    ratio = min_angles(r.positions, r.faces) / min_angles(Lp, Lf)[r.face_param]
    assert ratio.min() >= 0.5 * (1 - 1e-9)
    assert total_area(r.positions, r.faces) == pytest.approx(total_area(Lp, Lf), rel=1e-12)
    np.testing.assert_allclose(r.corner_bary.sum(axis=2), 1.0, atol=1e-12)
    assert r.corner_bary.min() >= 0.0
    rec = np.einsum("mkj,mjd->mkd", r.corner_bary, Lp[Lf[r.face_param]])
    np.testing.assert_allclose(rec, r.positions[r.faces], atol=1e-9 * np.ptp(Lp, axis=0).max())
    mesh = CrackMesh(r.positions, r.faces, face_param=r.face_param, corner_bary=r.corner_bary,
                     param_positions=Lp, param_faces=Lf)
    validate(mesh)
    L_vertices = r.vertex_l >= 0
    np.testing.assert_array_equal(r.positions[L_vertices], Lp[r.vertex_l[L_vertices]])


def test_refine_box_is_conforming_and_watertight():
    box = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
    Lp, Lf = np.asarray(box.vertices), np.asarray(box.faces)
    r = refine(Lp, Lf, 0.15)
    check_refinement(Lp, Lf, r, 0.15)
    assert is_watertight_oriented(r.faces)
    V, F = r.positions.shape[0], r.faces.shape[0]
    assert V - F // 2 * 3 + F == 2  # Euler characteristic of a sphere (E = 3F/2)
    assert F > 12 * 20


def test_refine_irregular_simplified_mesh(meshes):
    m = load_mesh(meshes / "teapot.stl")  # open: boundaries must subdivide conformingly
    Lp, Lf = simplify(m.positions, m.faces, target_faces=600)
    target = 0.5 * np.median(edge_lengths(Lp, Lf))
    r = refine(Lp, Lf, target)
    check_refinement(Lp, Lf, r, target)
    # open boundary: S's boundary edges are exactly L's boundary edges, subdivided
    _, cl = edge_use(Lf)
    _, cs = edge_use(r.faces)
    assert np.any(cl == 1) and np.any(cs == 1) and cs.max() <= 2


def test_refine_speed_2k_to_20k(meshes):
    m = load_mesh(meshes / "fandisk.obj")
    Lp, Lf = simplify(m.positions, m.faces, target_faces=2000)
    target = 0.5 * edge_lengths(Lp, Lf).mean()  # bisection leaves edges in (h/2, h]
    refine(Lp, Lf, target)  # warm-up
    t0 = time.perf_counter()
    r = refine(Lp, Lf, target)
    elapsed = time.perf_counter() - t0
    assert 15_000 <= r.faces.shape[0] <= 30_000
    assert edge_lengths(r.positions, r.faces).max() <= target
    assert elapsed < 1.0, f"refining 2k → {r.faces.shape[0]} faces took {elapsed:.2f} s"


def test_refine_arguments():
    p, f = icosphere(0)
    for t in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="target_edge"):
            refine(p, f, t)
    with pytest.raises(ValueError, match="max_faces"):
        refine(p, f, 1e-3, max_faces=10_000)
    with pytest.raises(ValueError, match="non-degenerate"):
        refine([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], 0.1)
    r = refine(p, f, 10.0)  # already fine enough: S = L
    np.testing.assert_array_equal(r.faces, f)
    assert r.passes == 0


def test_lift_onto_the_dense_input():
    P, F = icosphere(4)  # dense input, 5120 faces
    Lp, Lf = icosphere(1)  # coarse output mesh, 80 faces, inside the sphere
    r = refine(Lp, Lf, 0.1)
    bary = r.corner_bary.copy()
    lifted = lift(r, P, F)
    np.testing.assert_array_equal(r.corner_bary, bary)  # parameterisation untouched
    assert lifted.shape == r.positions.shape
    radius = np.linalg.norm(lifted, axis=1)
    assert radius.max() <= 1 + 1e-12 and radius.min() > 0.98
    # independent check: brute force over every input face for a sample of vertices
    T = P[F]
    sample = np.random.default_rng(0).choice(lifted.shape[0], 40, replace=False)
    for i in sample:
        q = np.repeat(r.positions[i][None], T.shape[0], axis=0)
        cp = trimesh.triangles.closest_point(T, q)
        best = cp[np.argmin(np.linalg.norm(cp - q, axis=1))]
        assert np.linalg.norm(best - lifted[i]) <= 1e-9
        dist = np.linalg.norm(trimesh.triangles.closest_point(T, np.repeat(lifted[i][None],
                                                                           T.shape[0], 0))
                              - lifted[i], axis=1).min()
        assert dist <= 1e-9  # on the input surface
    mesh = CrackMesh(lifted, r.faces, face_param=r.face_param, corner_bary=r.corner_bary)
    validate(mesh)


def test_closest_point_kernel():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    cases = {(0.2, 0.3, 5.0): (0.2, 0.3, 0.0),  # interior
             (-1.0, -1.0, 0.0): (0.0, 0.0, 0.0),  # vertex a
             (3.0, -0.5, 1.0): (1.0, 0.0, 0.0),  # vertex b
             (0.5, -2.0, 0.0): (0.5, 0.0, 0.0),  # edge ab
             (1.0, 1.0, -1.0): (0.5, 0.5, 0.0),  # edge bc
             (-3.0, 0.5, 0.0): (0.0, 0.5, 0.0)}  # edge ca
    for q, want in cases.items():
        got = closest_point_on_triangles(np.array([q]), a, b, c)[0]
        np.testing.assert_allclose(got, want, atol=1e-15)
    rng = np.random.default_rng(3)
    t = rng.normal(size=(5000, 3, 3))
    p = 2 * rng.normal(size=(5000, 3))
    np.testing.assert_allclose(closest_point_on_triangles(p, t[:, 0], t[:, 1], t[:, 2]),
                               trimesh.triangles.closest_point(t, p), atol=1e-12)
    # the candidate search agrees with brute force on a mesh of very uneven faces
    box = trimesh.creation.box()
    r = refine(np.asarray(box.vertices), np.asarray(box.faces), 0.3)
    Vp = np.vstack([r.positions, box.vertices])
    Vf = np.vstack([r.faces[: r.faces.shape[0] // 2], box.faces + r.positions.shape[0]])
    q = rng.uniform(-1, 1, size=(300, 3))
    _, _, dist = closest_points(q, Vp, Vf)
    T = Vp[Vf]
    for i in range(0, 300, 10):
        all_cp = trimesh.triangles.closest_point(T, np.repeat(q[i][None], T.shape[0], 0))
        d = np.linalg.norm(all_cp - q[i], axis=1)
        assert dist[i] == pytest.approx(d.min(), abs=1e-12)
    assert refine_mod.LIFT_CHUNK > 0
