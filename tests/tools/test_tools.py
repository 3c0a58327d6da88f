"""Every tools/ script runs, with tiny settings, and prints what it promises (one
``name: value`` line per figure for the benchmarks)."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from conftest import REPO

pytestmark = pytest.mark.usefixtures("gl")   # the bake tools need a real EGL context
TOOLS = REPO / "tools"
FIGURE = re.compile(r"^[a-z][a-z0-9_-]*: \S")


def run(script: str, *args: str) -> str:
    done = subprocess.run([sys.executable, str(TOOLS / script), *args], capture_output=True,
                          text=True, timeout=600, cwd=REPO, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def figures(out: str) -> dict[str, str]:
    lines = out.strip().splitlines()
    assert lines and all(FIGURE.match(line) for line in lines), out
    return dict(line.split(": ", 1) for line in lines)


def test_every_tool_has_a_smoke_test():
    assert {p.name for p in TOOLS.glob("*.py")} == {
        "bench_sim.py", "bench_bake.py", "bench_flatness.py", "bench_large.py",
        "bench_raster.py", "bench_rounds.py", "bench_tiers.py", "claims.py", "corpus.py",
        "compare_modes.py", "gallery.py", "make_preset_images.py", "tile_seams.py",
        "bench_batch.py"}, \
        "a new tool needs a smoke test here"


def test_bench_flatness_quick():
    f = figures(run("bench_flatness.py", "--quick"))
    assert int(f["sphere_mud_texels"]) > 0
    assert 0 <= float(f["sphere_mud_tilt_median_deg"]) <= float(f["sphere_mud_tilt_p99_deg"])


def test_bench_sim_quick():
    f = figures(run("bench_sim.py", "--quick", "--repeat", "1"))
    assert len(f) >= 3 and all(float(v) >= 0 for v in f.values())


def test_bench_sim_scaling_quick():
    f = figures(run("bench_sim.py", "--only-scale", "--quick", "--tol", "0.01"))
    for k in (128,):
        assert int(f[f"mud_{k}_events"]) > 0 and float(f[f"per_event_ms_{k}"]) > 0
        assert float(f[f"mud_{k}_rss_mb_1t"]) > 10 and f"mud_{k}_sim_s_2t" in f


def test_compare_modes_quick():
    f = figures(run("compare_modes.py", "--quick", "--mode", "integrator=chebyshev",
                    "active_tol=0.01"))
    assert float(f["euler_288_mean_length"]) > 0
    assert abs(float(f["integratorchebyshev_288_vs_euler_length_rel"])) < 1
    assert abs(float(f["active_tol0p01_288_vs_euler_length_rel"])) < 1
    assert (float(f["integratorchebyshev_288_mean_evaluations"])
            <= float(f["integratorchebyshev_288_mean_euler_steps"]))


def test_bench_bake_quick():
    f = figures(run("bench_bake.py", "--quick"))
    for key in ("simulate_s", "rasterize_s", "bake_s", "gather_s", "write_s", "total_s"):
        assert float(f[key]) >= 0, key
    assert float(f["total_s"]) >= float(f["bake_s"]) and int(f["crack_events"]) > 0
    assert float(f["tile_total_s"]) >= float(f["tile_bake_s"]) > 0
    assert int(f["tile_crack_events"]) > 0


def test_bench_batch_quick():
    f = figures(run("bench_batch.py", "--quick", "--repeat", "1"))
    assert int(f["jobs"]) == 2 and float(f["batch_1_worker_s"]) > 0
    assert float(f["batch_2_workers_s"]) > 0 and float(f["batch_2_over_1"]) > 0


def test_bench_raster_quick():
    f = figures(run("bench_raster.py", "--quick", "--repeat", "1"))
    assert "renderer" in f and any(k.startswith("raster_") for k in f)


def test_bench_rounds_quick():
    f = figures(run("bench_rounds.py", "--cells", "8", "--seeds", "1", "--bands", "0.85"))
    assert float(f["paper_loop_s"]) > 0 and float(f["band_85_length_ratio"]) > 0


def test_bench_tiers_quick():
    f = figures(run("bench_tiers.py", "--quick"))
    for name in ("mud", "crackle-glaze"):
        assert float(f[f"{name}_draft_s"]) > 0 and int(f[f"{name}_draft_events"]) > 0
        assert int(f[f"{name}_draft_sim_triangles"]) > 1000


def test_claims_quick():
    f = figures(run("claims.py", "--quick"))
    for key in ("mud_m4", "mud_null_m4_p90", "mud_m4_interior", "mud_disk_m4",
                "tortuosity_ratio", "mud_closed_ends",
                "wood_grain_within20", "glaze_base_perpendicular20", "glaze_axis_m2",
                "curvature_bias_axis20", "image_stress_letters", "tube_m4"):
        assert 0 <= float(f[key]) < 100, key


def test_tile_seams_quick():
    f = figures(run("tile_seams.py", "--quick", "--presets", "mud,wood-grain"))
    for name in ("mud", "wood-grain"):
        assert 0 <= float(f[f"{name}_64_median"]) <= float(f[f"{name}_64_worst"]) <= 1.2
        passed, total = map(int, f[f"{name}_64_pass"].split("/"))
        assert passed == total > 10  # the shipped maps pass the seam check
        assert f"{name}_64_crack_mask_x" in f


def test_gallery_quick(tmp_path):
    f = figures(run("gallery.py", "--quick", "--out", str(tmp_path), "--size", "32",
                    "--tile-presets", "mud,wood-grain,glass-impact"))
    names = {p.stem for p in tmp_path.glob("*.png")}
    assert names == {k[:-2] for k in f if not k.startswith("tile_")} and \
        len(names) == len(list((REPO / "presets").glob("*.toml")))
    tiles = {p.stem for p in (tmp_path / "tiles").glob("*.png")}
    assert tiles == {k[5:-2] for k in f if k.startswith("tile_")}
    assert tiles == {"mud", "wood-grain"}   # glass-impact does not tile


def test_make_preset_images_reproduces_the_shipped_images(tmp_path):
    run("make_preset_images.py", "--out", str(tmp_path))
    for name in ("image-stress.png", "image-stress-region.png"):
        assert (tmp_path / name).read_bytes() == (REPO / "presets" / name).read_bytes()


TINY = ["--set", "bake.sim_triangles=600", "--set", "bake.output_faces=300"]


def test_corpus_quick(tmp_path):
    """One good mesh and one that cannot be baked: a line each, then the count."""
    import trimesh

    trimesh.creation.box().export(str(tmp_path / "Box One.obj"))
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    done = subprocess.run([sys.executable, str(TOOLS / "corpus.py"), str(tmp_path),
                           "--resolution", "64", "--set", "quality=draft", *TINY],
                          capture_output=True, text=True, timeout=600, cwd=REPO, check=False)
    assert done.returncode == 1, done.stderr[-2000:]  # not every mesh baked
    f = figures(done.stdout)
    assert f["box_one_obj"].startswith("ok;") and "repairs:" in f["box_one_obj"]
    assert f["flat_obj"].startswith("FAILED;") and "degenerate" in f["flat_obj"]
    assert f["baked"] == "1/2"


def test_bench_large_quick():
    f = figures(run("bench_large.py", "--triangles", "20000", "--resolution", "64",
                    "--soup", *TINY))
    assert int(f["scan_triangles"]) >= 20000 and "welded_vertices" in f["repairs"]
    assert int(f["output_faces"]) <= 400 and float(f["peak_rss_mib"]) > 0
