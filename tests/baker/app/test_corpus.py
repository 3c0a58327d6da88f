"""Every shared real mesh bakes — repaired, unwrapped, simulated — with mud and one
other preset, and the files validate (Khronos glTF validator 0 errors / 0 warnings, pxr).

The meshes are ../shared/meshes (see its README; skipped cleanly where the folder is
absent).  Draft quality at 96² with a small simulation keeps each bake to seconds; the
full-size figures (mud at 256²) are ``tools/corpus.py``'s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import faces_without_texels, shared_mesh

from baker.app.api import bake_asset, write_asset
from baker.formats.gltf_validate import validate_gltf
from baker.formats.usd_validate import validate_usd

MESHES = ("BoxTextured.glb", "boolean.glb", "cycloidal.ply", "fandisk.obj", "fuze.obj",
          "monkey.glb", "multibody.stl", "no_indices_3storybuilding.glb",
          "octagonal_pocket.ply", "quadknot.obj", "rabbit.obj", "teapot.stl")
#: the second preset of each mesh, in turn (every kind of pass: lines, curl, fields)
OTHERS = ("mud-curled", "crackle-glaze", "wood-grain", "glass-impact", "curvature-density",
          "mud-jagged", "crackle-glass", "wood-rings", "image-stress", "curvature-bias",
          "mud-curled", "crackle-glaze")
FAST = ["quality=draft", "bake.resolution=96", "bake.sim_triangles=1000",
        "bake.output_faces=400"]
#: what each shared mesh is known to need (its README): these repairs must be reported
EXPECTED = {"cycloidal.ply": "non_manifold_edges", "no_indices_3storybuilding.glb":
            "non_manifold_edges", "multibody.stl": "flipped_faces",
            "teapot.stl": "welded_vertices", "octagonal_pocket.ply": "welded_vertices"}


def every_face_has_texels(result) -> None:
    """Every output face has a texel of its own chart that a bilinear sample on it reads
    (``conftest.faces_without_texels``): faces of a texel or two whose simulation faces
    hit no raster sample (before: the clustered boolean.glb 5 of 310, cycloidal.ply 2 of
    244 at 96²) are drawn conservatively into their nearest free texel."""
    missing = faces_without_texels(result)
    assert missing.size == 0, f"{missing.size} of {result.L.faces.shape[0]} faces get no texel"
    L = result.L
    R = result.coverage.shape[0]
    t = L.uv[L.atlas_faces] * R
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) / 2
    assert area.min() > 1e-6, "a face has a degenerate UV triangle"


@pytest.mark.usefixtures("gl")
@pytest.mark.parametrize("name, other", list(zip(MESHES, OTHERS)))
def test_shared_mesh_bakes_and_validates(tmp_path, gltf_validator, name, other):
    path = shared_mesh(name)
    for preset in ("mud", other):
        baked = bake_asset(path, preset, overrides=FAST, seed=1)
        res = baked.result
        assert res.sim.n_events > 0, f"{name} with {preset}: no crack"
        every_face_has_texels(res)
        if name in EXPECTED:
            assert res.repairs[EXPECTED[name]] > 0, res.repairs
        written = write_asset(baked, tmp_path / preset, formats=("glb", "usda"))
        report = validate_gltf(written.assets["glb"])
        assert report.errors == 0 and report.warnings == 0, report.format()
        usd = validate_usd(written.assets["usda"])
        assert usd.errors == [] and usd.ok, usd.errors
        manifest = json.loads(written.manifest.read_text())
        assert manifest["repairs"] == {k: int(v) for k, v in res.repairs.items()}
        assert manifest["meters_per_unit"] == (1.0 if path.suffix == ".glb" else None)
        assert manifest["warnings"] == list(res.warnings)
