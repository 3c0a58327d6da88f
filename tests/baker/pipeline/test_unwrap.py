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
