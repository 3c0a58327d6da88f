"""Finding and installing the Khronos glTF validator (baker.formats.gltf_validate): the
first use installs the pinned npm package into the user cache, once, even when several
processes ask at the same time; without Node or npm the error is one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import REPO, require_tool

from baker.app.cli import main
from baker.formats import gltf_validate as vg



def test_missing_node_or_npm_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(vg.VALIDATOR_ENV, raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "no-tools"))
    with pytest.raises(vg.ValidatorUnavailable) as info:
        vg.find_validator()
    msg = str(info.value)
    assert "\n" not in msg and "Node.js" in msg and "npm" in msg
    asset = tmp_path / "a.glb"
    asset.write_bytes(b"glTF")
    assert main(["validate", str(asset)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Node.js" in err and "Traceback" not in err


def test_nothing_is_installed_unless_asked(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(vg.VALIDATOR_ENV, raising=False)
    with pytest.raises(vg.ValidatorUnavailable, match="--install"):
        vg.find_validator(install=False)
    assert not (tmp_path / "cache").exists()
    assert vg.install_dir() == tmp_path / "cache" / "crackbake" / \
        f"gltf-validator-{vg.VALIDATOR_VERSION}"


def test_first_use_installs_once_into_a_fresh_user_cache(tmp_path):
    """Two processes validate at once with an empty cache: one npm install, both find it."""
    for tool in ("node", "npm"):
        require_tool(tool, "the Khronos glTF validator installs with npm and runs on Node.js")
    env = {k: v for k, v in os.environ.items() if k != vg.VALIDATOR_ENV}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    code = "from baker.formats import gltf_validate as vg; print(vg.find_validator())"
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    found = {o[0].strip() for o in outs}
    expected = tmp_path / "cache" / "crackbake" / f"gltf-validator-{vg.VALIDATOR_VERSION}" / \
        "node_modules" / "gltf-validator"
    assert found == {str(expected)}
    assert json.loads((expected / "package.json").read_text())["version"] == vg.VALIDATOR_VERSION
    left = sorted(p.name for p in (tmp_path / "cache" / "crackbake").iterdir())
    assert left == [f".gltf-validator-{vg.VALIDATOR_VERSION}.lock",
                    f"gltf-validator-{vg.VALIDATOR_VERSION}"]      # no temporary folder


def test_validator_found_through_env_var(monkeypatch, gltf_validator):
    found = gltf_validator
    monkeypatch.setenv(vg.VALIDATOR_ENV, str(found.parent))   # a node_modules folder
    monkeypatch.setenv("XDG_CACHE_HOME", "/nonexistent")       # not from the cache
    assert vg.find_validator(install=False) == found
