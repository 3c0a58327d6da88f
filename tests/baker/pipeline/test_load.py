"""Loading and repairing input meshes (baker.pipeline.load, .repair, .input_textures).

Real meshes come from ../shared/meshes (see its README); tests that need them skip when
that folder is absent (a fresh clone).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from mesh_checks import edge_use, is_watertight_oriented

from baker.pipeline.load import InputError, load_mesh, load_mesh_arrays
from sim.mesh import CrackMesh


def test_teapot_stl_soup_is_welded(meshes):
    m = load_mesh(meshes / "teapot.stl")
    assert m.n_faces == 894
    assert m.n_vertices < 3 * m.n_faces / 4  # a soup has 3 × faces vertices
    # a soup of 3 × 894 corners; one vertex where two fans meet only there is split
    assert m.repairs["welded_vertices"] == 3 * 894 - m.n_vertices + m.repairs["split_vertices"]
    assert np.unique(m.positions, axis=0).shape[0] == m.n_vertices - m.repairs["split_vertices"]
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
    # the embedded PNG decoded (the same decoder as the preview's): float32 in [0, 1]
    assert isinstance(tex, np.ndarray) and tex.dtype == np.float32 and tex.ndim == 3
    assert tex.shape[:2] == (256, 256) and 0.0 <= tex.min() and tex.max() <= 1.0
    np.testing.assert_allclose(tex * 255, np.round(tex * 255), atol=1e-4)  # an 8-bit image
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
                         "unused_vertices": 1, "non_manifold_edges": 0, "split_vertices": 0,
                         "flipped_faces": 0}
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


# --------------------------------------------------------------------------- materials
def test_fuze_material_from_its_mtl(meshes):
    m = load_mesh(meshes / "fuze.obj")
    assert len(m.materials) == 1 and m.face_material.shape == (m.n_faces,)
    assert np.all(m.face_material == 0)
    mat = m.materials[0]
    assert mat.name == "a-super-duper-material"
    assert mat.base_color_texture == meshes / "fuze uv.jpg"
    np.testing.assert_allclose(m.material_uv, m.uv)
    assert m.meters_per_unit is None  # OBJ does not say


def test_box_textured_material_from_gltf(meshes):
    m = load_mesh(meshes / "BoxTextured.glb")
    (mat,) = m.materials
    assert mat.name == "Texture" and mat.base_color_factor == (1.0, 1.0, 1.0, 1.0)
    assert mat.metallic == 0.0 and mat.roughness == 1.0  # the glTF default roughness
    assert isinstance(mat.base_color_texture, np.ndarray)
    assert mat.base_color_texture is m.base_color_texture
    assert np.all(m.face_material == 0) and m.meters_per_unit == 1.0


def test_obj_materials_per_face(tmp_path):
    (tmp_path / "two.mtl").write_text("newmtl red\nKd 1 0 0\nd 0.5\nNs 250\n"
                                      "newmtl blue\nKd 0 0 1\nPm 0.25\n")
    (tmp_path / "two.obj").write_text(
        "mtllib two.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 0 0\n"
        "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nvt 0.5 0.5\n"
        "usemtl red\nf 1/1 2/2 3/3\nusemtl blue\nf 2/2 4/4 3/3\nf 2/5 5/2 4/4\n")
    m = load_mesh(tmp_path / "two.obj")
    assert m.n_faces == 3 and sorted(x.name for x in m.materials) == ["blue", "red"]
    by = {x.name: x for x in m.materials}
    assert by["red"].base_color_factor == (1.0, 0.0, 0.0, 0.5)
    assert by["red"].roughness == pytest.approx(1.0 - np.sqrt(0.25))
    assert by["red"].metallic is None and by["blue"].metallic == 0.25
    assert by["blue"].roughness is None and by["blue"].base_color_texture is None
    # each face knows its material: the red face is the one at the origin
    names = [m.materials[i].name for i in m.face_material]
    centroid = m.positions[m.faces].mean(axis=1)
    red = int(np.argmin(np.linalg.norm(centroid, axis=1)))
    assert names[red] == "red" and names.count("blue") == 2
    # vertex 2 (1, 0, 0) carries two different uvs: a seam, not welded
    at = np.nonzero(np.all(m.positions == [1.0, 0.0, 0.0], axis=1))[0]
    assert at.size == 2 and not np.allclose(m.material_uv[at[0]], m.material_uv[at[1]])
    assert m.surface_vertex[at[0]] == m.surface_vertex[at[1]]  # one surface vertex
    _, sf = m.surface()
    np.testing.assert_array_equal(sf, m.surface_vertex[m.faces])


def test_gltf_scene_materials_and_material_uv(tmp_path):
    box = trimesh.creation.box()
    red = trimesh.visual.material.PBRMaterial(name="red", baseColorFactor=[255, 0, 0, 255],
                                              metallicFactor=0.0, roughnessFactor=0.5)
    textured = box.copy()
    textured.visual = trimesh.visual.TextureVisuals(
        uv=np.random.default_rng(0).random((box.vertices.shape[0], 2)), material=red)
    plain = box.copy()
    plain.apply_translation([3.0, 0.0, 0.0])
    scene = trimesh.Scene()
    scene.add_geometry(textured, node_name="a", geom_name="a")
    scene.add_geometry(plain, node_name="b", geom_name="b")
    path = tmp_path / "scene.glb"
    scene.export(str(path))
    m = load_mesh(path)
    assert m.n_faces == 24 and m.uv is None and m.repairs["dropped_uvs"] == 1
    (mat,) = m.materials
    assert mat.name == "red" and mat.base_color_factor == (1.0, 0.0, 0.0, 1.0)
    assert mat.metallic == 0.0 and mat.roughness == 0.5
    left = m.positions[m.faces].mean(axis=1)[:, 0] < 1.5
    assert np.all(m.face_material[left] == 0) and np.all(m.face_material[~left] == -1)
    vleft = m.positions[:, 0] < 1.5
    assert np.isfinite(m.material_uv[vleft]).all() and np.isnan(m.material_uv[~vleft]).all()
    for part in load_mesh(path, flatten=False):
        assert part.face_material.shape == (part.n_faces,)


def test_repairs_keep_face_material_aligned():
    """Dropped degenerate/duplicate faces take their material entries with them."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0]], float)
    faces = np.array([[0, 1, 2], [0, 0, 1], [1, 3, 2], [2, 1, 0], [0, 1, 4]])
    from baker.pipeline.load import InputMaterial, _finish

    mats = tuple(InputMaterial(n, (1.0, 1.0, 1.0, 1.0), None) for n in "abcde")
    m = _finish(pos, faces, None, False, None, mats, np.arange(5), "t", None, {}, label="t")
    # face 1 is degenerate, face 3 duplicates face 0; faces 0, 2, 4 remain
    assert [x.name for x in m.materials] == ["a", "c", "e"]
    np.testing.assert_array_equal(m.face_material, [0, 1, 2])
