"""A real engine imports the baked asset headless: Godot 3 (Debian's godot3-server).

The glb goes into a throw-away Godot project, the editor imports it (``--editor --quit``
under a time limit), and a SceneTree script loads the imported scene and prints what the
engine made of the material.  .ci/run installs godot3-server; without it the test skips
(fails under CRACKBAKE_REQUIRE_ALL, as in CI).
"""

from __future__ import annotations

import shutil
import subprocess
import time

from conftest import egl_or_skip, mud_passes, require_tool

from baker.formats.write import write_package
from baker.package.gather import gather
from baker.pipeline.bake import bake
from baker.pipeline.load import load_mesh_arrays
from baker.pipeline.settings import BakeSettings
from sim import primitives

SCRIPT = """extends SceneTree

func find_mesh(n):
\tif n is MeshInstance:
\t\treturn n
\tfor c in n.get_children():
\t\tvar m = find_mesh(c)
\t\tif m != null:
\t\t\treturn m
\treturn null

func _init():
\tvar scene = load("res://asset.glb")
\tif scene == null:
\t\tprint("CRACKBAKE_IMPORT: failed")
\t\tquit()
\t\treturn
\tvar mi = find_mesh(scene.instance())
\tvar mat = mi.mesh.surface_get_material(0)
\tprint("CRACKBAKE_TRIANGLES: ", mi.mesh.surface_get_array_index_len(0) / 3)
\tprint("CRACKBAKE_NORMAL_ENABLED: ", mat.normal_enabled)
\tprint("CRACKBAKE_NORMAL_TEXTURE: ", mat.normal_texture.get_width() if mat.normal_texture else 0)
\tprint("CRACKBAKE_ALBEDO_TEXTURE: ", mat.albedo_texture.get_width() if mat.albedo_texture else 0)
\tquit()
"""


def godot_import(tmp_path, glb) -> dict[str, str]:
    """Import ``glb`` into a throw-away Godot project and report what the engine made of
    it (the ``CRACKBAKE_*`` lines of :data:`SCRIPT`)."""
    godot = require_tool("godot3-server", "Debian's Godot 3 headless (.ci/run installs it)")
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "project.godot").write_text('config_version=4\n\n[application]\n'
                                        'config/name="crackbake-import-check"\n')
    (proj / "check.gd").write_text(SCRIPT)
    shutil.copy(glb, proj / "asset.glb")
    # Godot 3.2's headless editor imports and then does not exit: wait for the import
    # (the .md5 stamp is written last), then stop it
    editor = subprocess.Popen([godot, "--path", str(proj), "--editor", "--quit"],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and editor.poll() is None:
            if list((proj / ".import").glob("asset.glb-*.md5")):
                time.sleep(1.0)
                break
            time.sleep(0.25)
    finally:
        editor.kill()
        editor.wait()
    assert list((proj / ".import").glob("asset.glb-*.scn")), "Godot did not import the glb"
    out = subprocess.run([godot, "--path", str(proj), "-s", "check.gd"], capture_output=True,
                         text=True, timeout=120, stdin=subprocess.DEVNULL).stdout
    got = dict(line.split(": ", 1) for line in out.splitlines() if line.startswith("CRACKBAKE_"))
    assert got.get("CRACKBAKE_IMPORT") != "failed", out
    return got


def test_godot_imports_the_glb_with_its_normal_map(tmp_path):
    require_tool("godot3-server", "Debian's Godot 3 headless (.ci/run installs it)")
    egl_or_skip()
    pos, faces = primitives.plane(8, jitter=0.0)
    res = bake(load_mesh_arrays(pos, faces, name="tile"), passes=mud_passes(),
               settings=BakeSettings(resolution=128, sim_triangles=2000, output_faces=None),
               seed=1)
    ex = write_package(gather(res), tmp_path / "out", formats=("glb",))
    got = godot_import(tmp_path, ex.assets["glb"])
    assert int(got["CRACKBAKE_TRIANGLES"]) == res.L.atlas_faces.shape[0]
    assert got["CRACKBAKE_NORMAL_ENABLED"] == "True"
    assert int(got["CRACKBAKE_NORMAL_TEXTURE"]) == 128
    assert int(got["CRACKBAKE_ALBEDO_TEXTURE"]) == 128


def test_godot_imports_a_tile_material_sample(tmp_path):
    """The 2 × 2 sample plane of a tileable material (8 triangles) with its maps."""
    from baker.app.api import bake_asset, write_asset

    require_tool("godot3-server", "Debian's Godot 3 headless (.ci/run installs it)")
    egl_or_skip()
    baked = bake_asset(None, "mud", seed=1, tile=True,
                       overrides=["tile.resolution=128", "tile.triangles=1200"])
    written = write_asset(baked, tmp_path / "out", formats=("glb",))
    got = godot_import(tmp_path, written.assets["glb"])
    assert int(got["CRACKBAKE_TRIANGLES"]) == 8
    assert got["CRACKBAKE_NORMAL_ENABLED"] == "True"
    assert int(got["CRACKBAKE_NORMAL_TEXTURE"]) == 128
    assert int(got["CRACKBAKE_ALBEDO_TEXTURE"]) == 128
