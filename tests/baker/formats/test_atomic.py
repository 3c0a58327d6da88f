"""Temp-then-rename folders (baker.formats.atomic.folder_via_temp): a failure at any point
— inside the block, or in the swap after the previous folder was moved aside — leaves no
hidden folder and the previous folder byte for byte as it was."""

from __future__ import annotations

import os

import pytest

from baker.formats import atomic
from baker.formats.atomic import folder_via_temp


def snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture
def previous(tmp_path):
    """``tmp_path/asset`` holding a good earlier output."""
    with folder_via_temp(tmp_path / "asset") as work:
        (work / "a.png").write_bytes(b"old a")
        (work / "b.glb").write_bytes(b"old b")
    return tmp_path / "asset", snapshot(tmp_path / "asset")


def test_success_replaces_the_folder_and_leaves_nothing_hidden(tmp_path, previous):
    dest, _ = previous
    with folder_via_temp(dest) as work:
        assert work.parent == tmp_path and work.name.startswith(".asset.")
        (work / "c.usda").write_bytes(b"new")
    assert snapshot(dest) == {"c.usda": b"new"}
    assert os.listdir(tmp_path) == ["asset"]


def test_a_failure_in_the_block_keeps_the_previous_folder(tmp_path, previous):
    dest, before = previous
    with pytest.raises(OSError, match="disk full"):
        with folder_via_temp(dest) as work:
            (work / "a.png").write_bytes(b"new a, half the files written")
            raise OSError("disk full (simulated)")
    assert snapshot(dest) == before
    assert os.listdir(tmp_path) == ["asset"], "a hidden temporary folder was left"


def test_a_failed_swap_puts_the_previous_folder_back(tmp_path, previous, monkeypatch):
    """The previous folder is already renamed aside when the rename of the new one fails
    (e.g. the parent's quota): it goes back, nothing hidden is left."""
    dest, before = previous
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append((os.path.basename(src), os.path.basename(dst)))
        if len(calls) == 2:                  # 1: dest → .old, 2: work → dest
            raise OSError("rename failed (simulated)")
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(OSError, match="rename failed"):
        with folder_via_temp(dest) as work:
            (work / "a.png").write_bytes(b"new a")
    monkeypatch.undo()
    assert calls[0][0] == "asset" and calls[0][1].startswith(".asset.old.")
    assert snapshot(dest) == before
    assert os.listdir(tmp_path) == ["asset"]
