"""The command line end to end: real files in a temp dir, exit codes, --json parsed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import assert_colour_tags, egl_or_skip

from baker.app.cli import main

TINY = ["--set", "bake.resolution=64", "--set", "bake.sim_triangles=1500",
        "--set", "bake.supersample=1", "--quiet"]


def test_bake_builtin_asset_json_summary(tmp_path, capsys):
    egl_or_skip()
    rc = main(["bake", "--preset", "mud", "--out", str(tmp_path), "--format", "glb,usda",
               "--frames", "3", "--json", *TINY])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    out = Path(summary["out"])
    assert Path(summary["assets"]["glb"]).exists() and Path(summary["assets"]["usda"]).exists()
    assert Path(summary["manifest"]).exists() and Path(summary["cracks"]).exists()
    assert len(summary["frames"]) == 3 and all(Path(f).exists() for f in summary["frames"])
    assert summary["crack_events"] > 0
    assert assert_colour_tags(out) >= 14     # 12 files (3 frames), 4 in the glb
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temp left behind"
    assert out.parent == tmp_path


def test_validate_command_on_outputs(tmp_path, capsys, gltf_validator):
    """Exit 0 on valid outputs, 1 on a broken file — and 1 because the validator ran and
    reported the file's error, not because something else failed."""
    egl_or_skip()
    assert main(["bake", "--out", str(tmp_path), "--format", "glb,usdz", "--json", *TINY]) == 0
    summary = json.loads(capsys.readouterr().out)
    rc = main(["validate", summary["assets"]["glb"], summary["assets"]["usdz"]])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert out.splitlines() == [f"{summary['assets']['glb']}: glTF 0 errors, 0 warnings",
                                f"{summary['assets']['usdz']}: USD 0 errors, 0 warnings"]
    assert err == ""
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF not really")
    assert main(["validate", str(bad)]) == 1
    out, err = capsys.readouterr()
    assert out.splitlines() == [f"{bad}: glTF 1 errors, 0 warnings",
                                "  ERROR GLB_INVALID_VERSION: Invalid GLB version value "
                                "1953459744."], out
    assert err == ""
    broken_usd = tmp_path / "broken.usda"
    broken_usd.write_text("#usda 1.0\ndef Mesh \"m\" {\n")
    assert main(["validate", str(broken_usd), str(tmp_path / "missing.glb")]) == 1
    out, err = capsys.readouterr()
    assert out.startswith(f"{broken_usd}: USD 1 errors") and "error: open:" in out, out
    assert err == f"{tmp_path / 'missing.glb'}: no such file\n"


def test_presets_listing_and_resolved_toml(capsys):
    assert main(["presets"]) == 0
    listing = capsys.readouterr().out
    assert "mud" in listing and "wood-grain" in listing
    assert main(["presets", "mud-jagged"]) == 0
    text = capsys.readouterr().out
    assert "alpha = 0.5" in text


def test_bad_preset_and_bad_input_exit_codes(tmp_path, capsys):
    """Each exit code with its one-line message naming the file or option and what was
    expected (an unrelated failure would give the same code)."""
    def run(argv, code):
        assert main(argv) == code
        out, err = capsys.readouterr()
        assert "Traceback" not in err and err.count("\n") == 1, err
        return err

    err = run(["bake", "--preset", "no-such-preset", "--out", str(tmp_path), "--quiet"], 2)
    assert "no-such-preset.toml: no such preset file (built-in presets: " in err
    err = run(["bake", "--set", "sim.alpha=1.2", "--out", str(tmp_path), "--quiet"], 2)
    assert "mud.toml (with overrides): sim.alpha: expected α in [0, 1]" in err and "1.2" in err
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not an obj\n")
    err = run(["bake", str(junk), "--out", str(tmp_path / "o"), "--quiet"], 1)
    assert err.startswith(f"crackbake: bake failed: {junk}: faces: no triangle faces found")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    err = run(["bake", "--format", "fbx", "--out", str(tmp_path), "--quiet"], 2)
    assert err == ("crackbake: --format: formats: expected some of glb, gltf, usda, usdc, "
                   "usdz, got ['fbx']\n")
    err = run(["bake", "--quality", "cinema", "--out", str(tmp_path), "--quiet"], 2)
    assert "quality" in err and "draft" in err and "paper" in err and "cinema" in err


def test_quality_tier_from_the_command_line(tmp_path, capsys):
    """--quality draft bakes the preset's draft tier (the --set overrides on top)."""
    egl_or_skip()
    rc = main(["bake", "--preset", "mud", "--quality", "draft", "--out", str(tmp_path),
               "--json", "--set", "bake.supersample=1", "--set", "bake.resolution=64",
               "--quiet"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["quality"] == "draft" and summary["crack_edges"] > 0
    # the draft tier's 5,000 triangles (S lands within a few per cent of the request,
    # cracking adds faces), not the preset's 20,000
    assert 4500 < summary["sim_triangles"] < 8000


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "baker.app.cli", "presets"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "mud" in r.stdout


def test_progress_lines_when_not_a_terminal_and_quiet_silences(tmp_path, capsys):
    egl_or_skip()
    assert main(["bake", "--out", str(tmp_path / "a"), *TINY[:-1]]) == 0
    err = capsys.readouterr().err
    for stage in ("load", "unwrap", "simulate", "post", "rasterize", "maps", "write"):
        assert f"mud: {stage}" in err
    assert main(["bake", "--out", str(tmp_path / "b"), *TINY]) == 0
    assert capsys.readouterr().err == ""


def test_batch_and_preview_commands(tmp_path, capsys):
    egl_or_skip()
    man = tmp_path / "batch.toml"
    man.write_text('out = "tree"\n[[asset]]\npresets = ["mud"]\n'
                   'set = ["bake.resolution=64", "bake.sim_triangles=1500", "bake.supersample=1"]\n'
                   '[[asset]]\ninput = "missing.obj"\npresets = ["mud"]\n')
    assert main(["batch", str(man), "--json", "--quiet"]) == 1  # one asset failed
    rep = json.loads(capsys.readouterr().out)
    assert rep["baked"] == 1 and rep["failed"] == 1
    (failed,) = [e for e in json.loads(Path(rep["report"]).read_text())["jobs"]
                 if e["status"] == "failed"]
    assert "missing.obj" in failed["error"], failed["error"]
    assert main(["batch", str(man), "--json", "--quiet"]) == 1
    assert json.loads(capsys.readouterr().out)["skipped"] == 1
    glb = next((tmp_path / "tree").rglob("*.glb"))
    out = tmp_path / "preview.png"
    assert main(["preview", str(glb), "-o", str(out), "--size", "64", "--views", "2",
                 "--quiet"]) == 0
    assert out.exists()
    out.unlink()
    nope = tmp_path / "nope.glb"
    assert main(["preview", str(nope), "-o", str(out), "--quiet"]) == 1
    assert capsys.readouterr().err == f"crackbake: preview failed: {nope}: no such file\n"
    assert not out.exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("oops = 1\n")
    assert main(["batch", str(bad), "--quiet"]) == 2
    assert capsys.readouterr().err == (f"crackbake: {bad}: oops: expected one of the keys out, "
                                       "formats, profile, seed, asset, got 'oops'\n")


def test_batch_cluster_options_are_checked(tmp_path, capsys, monkeypatch):
    """--cluster must be local:N, --scheduler and --cluster exclude each other, and an
    unreachable scheduler is one line naming it (exit 2), nothing written."""
    import socket

    from baker.app import batch_exec

    m = tmp_path / "b.toml"
    m.write_text('out = "o"\n[[asset]]\npresets = ["mud"]\nset = ["bake.resolution=32"]\n')
    for args, msg in ((["--cluster", "remote:3"], "--cluster: expected local:N"),
                      (["--cluster", "local:0"], "--cluster: expected local:N"),
                      (["--cluster", "local:1", "--scheduler", "tcp://127.0.0.1:1"],
                       "not both")):
        assert main(["batch", str(m), "--quiet", *args]) == 2
        assert msg in capsys.readouterr().err
    with socket.socket() as s:          # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(batch_exec, "CONNECT_TIMEOUT", 2)
    assert main(["batch", str(m), "--quiet", "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "o" / "mud").exists()
