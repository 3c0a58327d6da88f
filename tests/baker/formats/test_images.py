"""Image files (baker.formats.images): round trips through real OpenImageIO files, the
colour chunks each colour space writes, byte determinism, atomic writes."""

from __future__ import annotations

import os

import numpy as np
import pytest
from conftest import COLOUR_CHUNKS, SRGB_CHUNKS, png_chunks

from baker.formats.images import read_image, write_exr, write_png8, write_png16


def test_png8_round_trip_and_colour_chunks(tmp_path):
    rng = np.random.default_rng(5)
    img = rng.random((9, 13, 4)).astype(np.float32)
    for channels in (1, 2, 3, 4):
        for cs in ("sRGB", "linear", "raw"):
            p = tmp_path / f"c{channels}_{cs}.png"
            write_png8(p, img[:, :, :channels], cs)
            back, attrs = read_image(p)
            assert back.shape == (9, 13, channels) and attrs["bitdepth"] == 8
            assert np.abs(back - img[:, :, :channels]).max() <= 0.5 / 255 + 1e-7
            chunks = set(png_chunks(p.read_bytes()))
            assert "tIME" not in chunks
            assert chunks & COLOUR_CHUNKS == (SRGB_CHUNKS if cs == "sRGB" else set()), chunks
    # uint8 input is written as is
    u8 = (rng.random((4, 5, 3)) * 255).astype(np.uint8)
    write_png8(tmp_path / "u8.png", u8, "raw")
    back, _ = read_image(tmp_path / "u8.png")
    np.testing.assert_array_equal(np.rint(back * 255).astype(np.uint8), u8)


def test_png16_and_exr_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    img = rng.random((11, 7, 3)).astype(np.float32)
    write_png16(tmp_path / "h.png", img[:, :, 0], "linear")
    back, attrs = read_image(tmp_path / "h.png")
    assert back.shape == (11, 7, 1) and attrs["bitdepth"] == 16
    assert np.abs(back[:, :, 0] - img[:, :, 0]).max() <= 1 / 65535
    assert not set(png_chunks((tmp_path / "h.png").read_bytes())) & COLOUR_CHUNKS
    write_png16(tmp_path / "c.png", img, "sRGB")
    assert set(png_chunks((tmp_path / "c.png").read_bytes())) & COLOUR_CHUNKS == SRGB_CHUNKS
    hdr = np.concatenate([img * 100 - 20, img[:, :, :1]], axis=2).astype(np.float32)
    for cs, tag in (("linear", "lin_rec709_scene"), ("raw", "data")):
        write_exr(tmp_path / f"d_{cs}.exr", hdr, cs)
        back, attrs = read_image(tmp_path / f"d_{cs}.exr")
        np.testing.assert_array_equal(back, hdr)
        assert attrs["oiio:ColorSpace"] == tag and attrs["bitdepth"] == 32
    write_exr(tmp_path / "y.exr", hdr[:, :, 0], "raw")
    back, attrs = read_image(tmp_path / "y.exr")
    np.testing.assert_array_equal(back[:, :, 0], hdr[:, :, 0])


def test_writers_are_byte_deterministic(tmp_path):
    img = np.random.default_rng(7).random((16, 16, 3)).astype(np.float32)
    for name, write, cs in (("a.png", write_png8, "sRGB"), ("b.png", write_png16, "raw"),
                            ("c.exr", write_exr, "linear")):
        write(tmp_path / name, img, cs)
        first = (tmp_path / name).read_bytes()
        write(tmp_path / name, img, cs)                  # over an existing file
        write(tmp_path / ("again_" + name), img, cs)
        assert (tmp_path / name).read_bytes() == first
        assert (tmp_path / ("again_" + name)).read_bytes() == first
    exr = (tmp_path / "c.exr").read_bytes()
    assert b"capDate" not in exr and b"DateTime" not in exr   # nothing from the clock
    assert sorted(os.listdir(tmp_path)) == ["a.png", "again_a.png", "again_b.png",
                                            "again_c.exr", "b.png", "c.exr"]


def test_writers_leave_nothing_behind_on_failure(tmp_path):
    img = np.zeros((4, 4, 3), np.float32)
    for write in (write_png8, write_png16, write_exr):
        with pytest.raises(OSError):
            write(tmp_path / "missing" / "x.png", img, "raw")
        (tmp_path / "isdir.png").mkdir(exist_ok=True)
        with pytest.raises(OSError):                     # the rename onto a folder fails
            write(tmp_path / "isdir.png", img, "raw")
        assert sorted(os.listdir(tmp_path)) == ["isdir.png"]
        assert os.listdir(tmp_path / "isdir.png") == []
    with pytest.raises(ValueError, match="colorspace"):
        write_png8(tmp_path / "x.png", img, "srgb")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        write_png8(tmp_path / "x.png", img + 2.0, "raw")
    with pytest.raises(ValueError, match="finite"):
        write_exr(tmp_path / "x.exr", img * np.nan, "raw")
    with pytest.raises(ValueError, match="C ≤ 4"):
        write_png16(tmp_path / "x.png", np.zeros((4, 4, 5)), "raw")
    with pytest.raises(OSError, match="nothing.png"):
        read_image(tmp_path / "nothing.png")
    assert sorted(os.listdir(tmp_path)) == ["isdir.png"]
