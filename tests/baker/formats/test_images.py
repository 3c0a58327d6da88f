"""Image files (baker.formats.images): round trips through real OpenImageIO files, the
colour chunks each colour space writes, byte determinism, atomic writes."""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np
import pytest
from conftest import COLOUR_CHUNKS, SRGB_CHUNKS, png_chunks

from baker.formats.images import (RANGE_TOLERANCE, read_image, write_exr, write_png8,
                                  write_png16)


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


def _row_filters(data: bytes) -> set[int]:
    """The filter type byte of every row of a non-interlaced PNG (IHDR, IDAT inflated)."""
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        ihdr = body if kind == b"IHDR" else ihdr
        idat += body if kind == b"IDAT" else b""
        pos += 12 + length
    w, h, depth, colour = struct.unpack(">IIBB", ihdr[:10])
    channels = {0: 1, 4: 2, 2: 3, 6: 4}[colour]
    raw = zlib.decompress(idat)
    stride = 1 + w * channels * depth // 8
    assert len(raw) == h * stride
    return {raw[r * stride] for r in range(h)}


def test_png_rows_use_the_up_filter_and_quantise_to_the_nearest(tmp_path):
    """The writers ask libpng for the "up" row filter (the adaptive choice among all five
    is what made encoding slow); the pixels are as before: rint(clip(a, 0, 1) · max)."""
    rng = np.random.default_rng(8)
    img = rng.random((33, 17, 3)).astype(np.float32)
    img[0, 0] = (1.0 + 0.5 * RANGE_TOLERANCE, -0.5 * RANGE_TOLERANCE, 0.5 / 255)  # clipped, tie
    for name, write, top in (("a.png", write_png8, 255), ("b.png", write_png16, 65535)):
        write(tmp_path / name, img, "raw")
        assert _row_filters((tmp_path / name).read_bytes()) == {2}, name  # 2: up
        back, _ = read_image(tmp_path / name)
        want = np.rint(np.clip(img.astype(np.float64), 0.0, 1.0) * top)
        np.testing.assert_array_equal(np.rint(back.astype(np.float64) * top), want)
    for bad in (np.nan, np.inf, -np.inf, 1.01):
        img[3, 3, 1] = bad
        with pytest.raises(ValueError, match="finite|in \\[0, 1\\]"):
            write_png8(tmp_path / "bad.png", img, "raw")
    assert not (tmp_path / "bad.png").exists()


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
