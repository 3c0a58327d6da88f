"""The xatlas unwrap of L in a guarded child process (baker.pipeline.unwrap).

Real meshes come from ../shared/meshes (see its README); tests that need them skip when
that folder is absent (a fresh clone).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh
from mesh_checks import check_atlas

from baker.pipeline import unwrap as unwrap_mod
from baker.pipeline.load import load_mesh
from baker.pipeline.unwrap import UnwrapError, unwrap, uv_overlaps
from sim.primitives import icosphere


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
    # xatlas sees the mesh centred, of unit size (its epsilons are absolute)
    unit = (p - 0.5 * (p.min(axis=0) + p.max(axis=0))) / np.ptp(p, axis=0).max()
    np.testing.assert_allclose(calls[0], unit, rtol=0, atol=1e-15)
    moved = np.abs(calls[1] - calls[0]).max()
    assert 0 < moved <= unwrap_mod.JITTER * np.ptp(calls[0], axis=0).max()
    np.testing.assert_array_equal(calls[1], unwrap_mod.jitter(calls[0]))  # seeded
    check_atlas(a, p, f)


def test_unwrap_real_crash_of_the_child_gives_unwrap_error(monkeypatch):
    crash = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"
    monkeypatch.setattr(unwrap_mod, "_child_command", lambda: [sys.executable, "-c", crash])
    p, f = icosphere(1)
    with pytest.raises(UnwrapError, match="crashed.*again after jittering"):
        unwrap(p, f, resolution=128)


# --------------------------------------------------------------------------- never gives up
def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    pos = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    i = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.column_stack([i, i + 1, i + n + 2]),
                            np.column_stack([i, i + n + 2, i + n + 1])])
    return pos, faces


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_unwrap_is_scale_free(scale):
    """xatlas sees the mesh at unit size: a grid at 1e-6 or 1e6 units gets the atlas the
    unit grid gets (it used to fail to pack at 1e-6), its density in texels per unit
    scaled by 1/scale."""
    pos, faces = _grid(12)
    pos[:, 2] = 0.05 * np.sin(4 * pos[:, 0])  # not flat: one chart would be too easy
    ref = unwrap(pos, faces, resolution=128)
    a = unwrap(pos * scale, faces, resolution=128)
    check_atlas(a, pos * scale, faces)
    np.testing.assert_allclose(a.uv, ref.uv, atol=1e-6)
    assert a.texels_per_unit == pytest.approx(ref.texels_per_unit / scale, rel=1e-6)


def test_unwrap_faces_xatlas_leaves_out_get_their_own_charts():
    """Slivers below xatlas's (absolute) area epsilon end in no chart (chart index
    0xFFFFFFFF, which once became a 32 GiB allocation); they are charted apart and every
    face gets texels."""
    pos, faces = _grid(6)
    n = pos.shape[0]
    # slivers: fans of needle triangles along the grid's top edge, 1e-9 of its size thick
    extra = np.array([[x, 1.0 + 1e-9, 0.0] for x in np.linspace(0.05, 0.95, 7)])
    pos = np.concatenate([pos, extra])
    top = np.arange(6 * 7, 7 * 7)  # the last row of vertices, x = 0 .. 1
    slivers = np.array([[top[k + 1], top[k], n + k] for k in range(6)])
    faces = np.concatenate([faces, slivers])
    a = unwrap(pos, faces, resolution=128)
    assert a.proxy_faces >= 1
    check_atlas(a, pos, faces)


def test_unwrap_fits_with_less_padding_rather_than_fail():
    """Many separate charts that cannot fit with the padding asked for: packed with less
    (the bake then warns), not refused."""
    rng = np.random.default_rng(3)
    tris = rng.random((25, 1, 3)) * 10 + np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0.3]])
    pos = tris.reshape(-1, 3)
    faces = np.arange(pos.shape[0]).reshape(-1, 3)
    a = unwrap(pos, faces, resolution=64, padding_px=8)
    assert a.padding_px < 8
    check_atlas(a, pos, faces)


def test_unwrap_quadknot_at_256(meshes):
    """A long tube with many charts packs into 256² (it failed: 2 atlases)."""
    knot = load_mesh(meshes / "quadknot.obj")
    pos, faces = knot.surface()
    a = unwrap(pos, faces, resolution=256)
    check_atlas(a, pos, faces)
