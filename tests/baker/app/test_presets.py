"""Presets (baker.app.presets): every built-in preset loads, round-trips through TOML, merges
with ``extends``, rejects bad files with errors naming the file and key, takes overrides,
and (test_preset_claims.py) bakes end to end into the pattern it is named for."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import egl_or_skip

from baker.app.builtin_assets import ASSET_KINDS, build_asset
from baker.app.presets import (
    PresetError,
    apply_overrides,
    builtin_dir,
    list_presets,
    load_preset,
    resolve_dict,
    to_toml,
)

BUILTIN = ["mud", "mud-jagged", "mud-curled", "crackle-glaze", "crackle-glass",
           "glass-impact", "wood-grain", "wood-rings", "curvature-bias", "curvature-density",
           "image-stress"]


def test_list_presets_names_every_builtin_with_a_description():
    listed = dict(list_presets())
    assert set(BUILTIN) <= set(listed)
    for name in BUILTIN:
        assert listed[name] and "\n" not in listed[name] and "invalid" not in listed[name]


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_loads_and_round_trips(name, tmp_path):
    p = load_preset(name)
    assert p.name == name and p.description and p.scale
    assert p.passes() and all(ps.fields for ps in p.passes())
    text = to_toml(p)
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    q = load_preset(f)
    assert q == p
    assert resolve_dict(q) == resolve_dict(p)
    assert to_toml(q) == text


def test_preset_contents():
    mud = load_preset("mud")
    (ps,) = mud.passes()
    params, fields, reset = ps.params, ps.fields, ps.reset_stress
    assert not reset
    assert params.alpha == 0.85 and mud.bake.mask_mode == "gaps" and mud.bake.finish
    assert type(fields[0]).__name__ == "UniformShrinkage" and fields[0].jitter == 0.05
    assert load_preset("mud-jagged").sim.alpha == 0.5
    assert load_preset("mud-curled").bake.curl_lift > 0
    glaze = load_preset("crackle-glaze")
    assert glaze.sim.residual_constant == 0.25 and glaze.bake.mask_mode == "lines"
    assert glaze.fixed.selector == "below" and glaze.passes()[0].fields[0].rate > 0
    assert load_preset("glass-impact").sim.toughness == 1.5
    # a fixed selector marks the cup's base rim only
    a = build_asset(glaze.asset, glaze.asset_name)
    mask = glaze.fixed_selector()(a.positions, a.faces)
    assert mask.any() and np.all(a.positions[mask, 2] <= glaze.fixed.height)
    assert load_preset("mud").fixed_selector() is None
    grain = load_preset("wood-grain").passes()[0].fields[0]
    assert np.allclose(np.abs(grain.direction), (1, 0, 0))  # tension across a y grain


def test_two_passes(tmp_path):
    f = tmp_path / "two.toml"
    f.write_text('[sim]\ntoughness = 1.1\n[[passes]]\n[[passes]]\nreset_stress = true\n'
                 'sim = { alpha = 0.5 }\n[[fields]]\ntype = "uniform"\n'
                 '[[fields]]\ntype = "rings"\npass = 1\ncenter = [0, 0, 0]\naxis = [0, 0, 1]\n')
    p = load_preset(f)
    (s0, f0, r0), (s1, f1, r1) = [(q.params, q.fields, q.reset_stress) for q in p.passes()]
    assert (r0, r1) == (False, True)
    assert (s0.alpha, s1.alpha, s1.toughness) == (0.85, 0.5, 1.1)
    assert [type(x).__name__ for x in f0 + f1] == ["UniformShrinkage", "Rings"]
    g = tmp_path / "again.toml"
    g.write_text(to_toml(p))
    assert load_preset(g) == p


def test_build_asset_kinds(tmp_path):
    for kind in ASSET_KINDS:
        f = tmp_path / f"{kind}.toml"
        f.write_text(f'[asset]\nkind = "{kind}"\nedge = 0.05\nsubdivisions = 2\n')
        q = load_preset(f)
        m = build_asset(q.asset, q.asset_name)
        assert m.faces.shape[0] >= 2 and np.isfinite(m.positions).all()
        if kind == "bump":
            assert m.positions[:, 2].max() > 0.2
        if kind == "log":
            assert np.hypot(m.positions[:, 0], m.positions[:, 1]).max() < 0.6
        if kind in ("cylinder", "cup", "bump"):  # curved: finer than a simulation mesh
            assert m.faces.shape[0] > 500


def test_extends_merges_recursively(tmp_path):
    (tmp_path / "base.toml").write_text(
        'description = "base"\n[sim]\ntoughness = 1.2\nalpha = 0.7\n[bake]\nresolution = 256\n')
    (tmp_path / "child.toml").write_text(
        'extends = "base.toml"\n[sim]\nalpha = 0.4\n[[fields]]\ntype = "uniform"\n')
    p = load_preset(tmp_path / "child.toml")
    assert (p.sim.toughness, p.sim.alpha, p.bake.resolution) == (1.2, 0.4, 256)
    assert p.description == "base" and p.name == "child" and len(p.fields) == 1
    # a built-in parent by name
    (tmp_path / "m.toml").write_text('extends = "mud"\n[colors]\nsurface = [0.1, 0.2, 0.3]\n')
    m = load_preset(tmp_path / "m.toml")
    assert m.colors.surface == (0.1, 0.2, 0.3) and m.fields == load_preset("mud").fields


def test_extends_cycle_is_an_error(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(PresetError, match="cycle"):
        load_preset(tmp_path / "a.toml")
    (tmp_path / "self.toml").write_text('extends = "self.toml"\n')
    with pytest.raises(PresetError, match="cycle"):
        load_preset(tmp_path / "self.toml")


@pytest.mark.parametrize("text, key, allowed", [
    ("[sim]\ntoughnes = 1.0\n", "sim.toughnes", "unknown key"),
    ("colour = 1\n", "colour", "unknown key"),
    ('[sim]\ntoughness = "high"\n', "sim.toughness", "expected a number"),
    ("[bake]\nresolution = 512.5\n", "bake.resolution", "expected an integer"),
    ("[colors]\nsurface = [0.5, 0.5]\n", "colors.surface", "3 numbers"),
    ("[sim]\nalpha = 1.2\n", "sim.alpha", "[0, 1]"),
    ("[sim]\ntoughness = -1.0\n", "sim.toughness", "positive"),
    ('[[fields]]\ntype = "cracks"\n', "fields[0].type", "uniform"),
    ('[[fields]]\ntype = "impact"\npoint = [0, 0, 0]\nradius = -0.4\n', "fields[0].radius", "> 0"),
    ('[[fields]]\ntype = "uniform"\ninitial = -1.0\n', "fields[0].initial", "≥ 0"),
    ('[[fields]]\ntype = "uniform"\nstrength = 1.0\n', "fields[0].strength", "unknown key"),
    ('[[fields]]\ntype = "uniform"\npass = 1\n', "fields[0].pass", "pass index"),
    ('[fixed]\nselector = "top"\n', "fixed.selector", "below"),
    ('[asset]\nkind = "teapot"\n', "asset.kind", "plane"),
    ("[colors]\nmetallic = 2.0\n", "colors.metallic", "[0, 1]"),
    ('[bake]\nmask_mode = "dots"\n', "bake.mask_mode", "lines"),
    ('[[passes]]\nsim = { alpha = 3.0 }\n', "passes[0].sim.alpha", "[0, 1]"),
    ('extends = "no-such-preset"\n', "extends", "built-in presets"),
    ('[[fields]]\ntype = "across_grain"\ngrain = [0, 0, 1]\n', "fields[0].grain", "not parallel"),
    ('[[fields]]\ntype = "rings"\ncenter = [0, 0, 0]\n', "fields[0].axis", "missing"),
    ('[[passes]]\nreset_stress = 1\n', "passes[0].reset_stress", "true or false"),
])
def test_bad_preset_errors_name_file_and_key(tmp_path, text, key, allowed):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(PresetError) as info:
        load_preset(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: {key}: "), msg
    assert allowed in msg, msg
    assert isinstance(info.value, ValueError)


def test_error_format_example(tmp_path):
    f = tmp_path / "mud.toml"
    f.write_text("[sim]\nalpha = 1.2\n")
    with pytest.raises(PresetError, match=r"mud\.toml: sim\.alpha: expected .*\[0, 1\].*got 1\.2"):
        load_preset(f)


def test_error_in_parent_names_the_parent(tmp_path):
    (tmp_path / "parent.toml").write_text("[sim]\nalpha = 1.2\n")
    (tmp_path / "child.toml").write_text('extends = "parent.toml"\n')
    with pytest.raises(PresetError, match=r"parent\.toml: sim\.alpha"):
        load_preset(tmp_path / "child.toml")


def test_missing_builtin_lists_the_builtins():
    with pytest.raises(PresetError, match="mud"):
        load_preset("no-such-preset")


def test_overrides():
    p = apply_overrides("mud", ["sim.alpha=0.5", "bake.resolution=512",
                                "colors.surface=[0.5,0.4,0.3]", "fields.0.initial=0.8",
                                "fixed.selector=open", "bake.output_faces=none"])
    assert p.sim.alpha == 0.5 and p.bake.resolution == 512
    assert p.colors.surface == (0.5, 0.4, 0.3) and dict(p.fields[0].params)["initial"] == 0.8
    assert p.fixed_selector() is not None and p.bake.output_faces is None
    assert load_preset("mud").sim.alpha == 0.85  # the file is untouched
    assert apply_overrides(p, ["sim.toughness=1.1"]).sim.toughness == 1.1
    assert apply_overrides("mud", []) == load_preset("mud")


@pytest.mark.parametrize("item, key", [
    ("sim.alpah=0.5", "sim.alpah"), ("sim.alpha=2", "sim.alpha"), ("nothing=1", "nothing"),
    ("bake.resolution=big", "bake.resolution"), ("fields.7.initial=1", "fields.7.initial"),
    ("sim.alpha", "sim.alpha"),
])
def test_bad_override_errors(item, key):
    with pytest.raises(PresetError) as info:
        apply_overrides("mud", [item])
    assert "presets/mud.toml" in str(info.value) and f": {key}" in str(info.value)


def test_image_stress_first_pass_cracks_the_dark_letters(tmp_path):
    """Fig. 9 through the whole baker: pass 0's stress comes from the shipped image (the
    word in a band across the middle, sampled through the output atlas), so its cracks lie
    in that band; pass 1 (reset, inverted image) cracks the surroundings."""
    egl_or_skip()
    from baker.app.api import bake_asset
    from baker.formats.images import read_grayscale
    from baker.package.cracks import crack_curves
    from baker.pipeline.fields import face_weights

    result = bake_asset(None, "image-stress", overrides=["bake.resolution=64",
                                                        "bake.sim_triangles=6000",
                                                        "bake.supersample=1"], seed=1).result
    res = result.sim
    _, uv, edges = crack_curves(result)
    # the image's darkness under each crack edge, through the atlas (charts may be rotated)
    dark = face_weights(read_grayscale(builtin_dir() / "image-stress.png"), uv[edges].mean(axis=1))
    first, second = res.crack_pass == 0, res.crack_pass == 1
    assert first.sum() > 20 and second.sum() > 20
    assert np.mean(dark[first] > 0.5) > 2 * np.mean(dark[second] > 0.5)
    assert np.mean(dark[first] > 0.5) > 0.5


PAPER_TRIANGLES = {  # the triangle count of each preset's figure in the paper (captions)
    "mud": 19602, "mud-jagged": 19602, "mud-curled": 19602, "crackle-glaze": 39611,
    "crackle-glass": 75000, "glass-impact": 4804, "wood-grain": 79202, "wood-rings": 79202,
    "curvature-bias": 105772, "curvature-density": 30008, "image-stress": 80000}


def test_every_builtin_preset_has_a_draft_and_a_paper_tier():
    names = {n for n, _ in list_presets()}
    assert names == set(PAPER_TRIANGLES)
    for name, n in PAPER_TRIANGLES.items():
        p = load_preset(name)
        assert {"draft", "paper"} <= set(p.tiers) and p.quality == "default"
        paper = apply_overrides(name, ["quality=paper"])
        draft = apply_overrides(name, ["quality=draft"])
        assert paper.quality == "paper" and paper.bake.sim_triangles == n
        assert draft.bake.sim_triangles < p.bake.sim_triangles <= max(n, 20000)
        assert paper.passes()[0].fields == p.passes()[0].fields  # tiers change scale only


def test_tier_precedence_and_errors(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text('[bake]\nsim_triangles = 1000\nresolution = 256\n'
                 '[tiers.big]\nbake = { sim_triangles = 9000 }\nsim = { alpha = 0.5 }\n')
    assert load_preset(f).bake.sim_triangles == 1000
    p = apply_overrides(f, ["quality=big"])
    assert (p.bake.sim_triangles, p.bake.resolution, p.sim.alpha) == (9000, 256, 0.5)
    q = apply_overrides(f, ["bake.sim_triangles=4000", "quality=big"])  # --set wins
    assert q.bake.sim_triangles == 4000 and q.sim.alpha == 0.5
    assert load_preset(tmp_path / "t.toml") == load_preset(f)
    g = tmp_path / "again.toml"
    g.write_text(to_toml(p))
    assert load_preset(g) == p and "big" in load_preset(g).tiers
    with pytest.raises(PresetError, match=r"quality: expected one of default, big"):
        apply_overrides(f, ["quality=huge"])
    f.write_text('[tiers.big]\nbake = { sim_triangle = 9000 }\n')
    with pytest.raises(PresetError, match=r"tiers\.big\.bake\.sim_triangle"):
        load_preset(f)
    f.write_text('[tiers.big]\nbake = { sim_triangles = 2 }\n')
    with pytest.raises(PresetError, match=r"tiers\.big\.bake\.sim_triangles"):
        load_preset(f)
    f.write_text('quality = "big"\n[tiers.big]\nbake = { sim_triangles = 9000 }\n')
    assert load_preset(f).bake.sim_triangles == 9000  # a file may choose its tier
