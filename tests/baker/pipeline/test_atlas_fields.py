"""Image-driven stress (§4.2.4, Fig. 9): a real PNG read with OpenImageIO, sampled through
the mesh's UVs at face centres, drives a simulation."""

from __future__ import annotations

import numpy as np
import pytest

from baker.formats.images import read_grayscale, write_png8
from baker.pipeline.fields import face_weights, sample_bilinear
from sim import CrackMesh, Masked, SimParams, UniformShrinkage, primitives, simulate
from sim.fields import face_centroid_uv


def write_gray(path, img):
    write_png8(path, np.repeat((img * 255 + 0.5).astype(np.uint8)[:, :, None], 3, axis=2), "sRGB")


def test_bilinear_sampling_of_known_image():
    img = np.array([[0.0, 1.0], [0.5, 0.25]], np.float32)  # row 0 is the top (v = 0)
    uv = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.5, 0.25]])
    np.testing.assert_allclose(sample_bilinear(img, uv), [0.0, 1.0, 0.5, 0.5], atol=1e-7)


def test_png_round_trip_and_errors(tmp_path):
    img = np.linspace(0, 1, 64, dtype=np.float32)[None, :].repeat(16, axis=0)
    write_gray(tmp_path / "ramp.png", img)
    back = read_grayscale(tmp_path / "ramp.png")
    assert back.shape == (16, 64)
    np.testing.assert_allclose(back, img, atol=1 / 255 + 1e-6)
    with pytest.raises(ValueError, match="missing.png"):
        read_grayscale(tmp_path / "missing.png")


def test_black_half_of_an_image_cracks_white_half_does_not(tmp_path):
    # the plane's UVs: u = x + 0.5, v = 0.5 − y (v down, glTF convention); left half black
    img = np.ones((32, 32), np.float32)
    img[:, :16] = 0.0
    write_gray(tmp_path / "stress.png", img)
    pos, faces = primitives.plane(36, rng=7)
    mesh = CrackMesh(pos, faces)
    corner_uv = np.stack([pos[faces][:, :, 0] + 0.5, 0.5 - pos[faces][:, :, 1]], axis=-1)
    w = face_weights(read_grayscale(tmp_path / "stress.png"), face_centroid_uv(mesh, corner_uv))
    assert w[mesh.centroids()[:, 0] < -0.05].min() > 0.99
    assert w[mesh.centroids()[:, 0] > 0.05].max() < 0.01
    res = simulate(mesh, SimParams(), [Masked(UniformShrinkage(1.0, jitter=0.05), w)], seed=7)
    x = res.crack_segments().mean(axis=1)[:, 0]
    seg = res.crack_segments()
    L = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    assert L[x < 0].sum() > 1.0 and L[x > 0.1].sum() < 0.05 * L[x < 0].sum()
