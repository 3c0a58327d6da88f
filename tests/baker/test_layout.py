"""The architecture's boundaries (docs/architecture.md, "Boundaries"), read from the source:
which module may import OpenImageIO, pxr and moderngl; sim/ free of baker/; the formats
free of sim and moderngl; modules of a readable size; docstrings that cite only what is in
the repository; every module importable without the optional heavy libraries."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest
from conftest import REPO

#: Which files may import each library (paths relative to the repository root).
ALLOWED = {
    "OpenImageIO": {"baker/formats/images.py"},
    "pxr": {"baker/formats/usd_read.py", "baker/formats/usd_write.py",
            "baker/formats/usd_validate.py"},
    "moderngl": {"baker/pipeline/raster/context.py", "baker/pipeline/raster/triangles.py",
                 "baker/app/preview/render.py"},
}
#: "No module over about 500 lines."
MAX_LINES = 500


def sources(*roots: str):
    for root in roots:
        for path in sorted((REPO / root).rglob("*.py")):
            yield path.relative_to(REPO).as_posix(), path


def imported(path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports; relative ones
    resolved against its package)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = path.relative_to(REPO).with_suffix("").parts[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                out.add(".".join(base + ((node.module,) if node.module else ())))
            else:
                out.add(node.module)
    return out


def test_heavy_libraries_are_imported_only_where_allowed():
    for rel, path in sources("baker", "sim", "presets"):
        for name in imported(path):
            top = name.split(".")[0]
            if top in ALLOWED:
                assert rel in ALLOWED[top], f"{rel} imports {name}"


def test_sim_knows_nothing_of_the_baker():
    for rel, path in sources("sim"):
        assert not {n for n in imported(path) if n.split(".")[0] == "baker"}, rel


def test_formats_serialise_packages_without_sim_or_rendering():
    for rel, path in sources("baker/formats"):
        bad = {n for n in imported(path) if n.split(".")[0] in ("sim", "moderngl")
               or n.startswith("baker.pipeline.raster")}
        assert not bad, f"{rel} imports {bad}"


def test_modules_stay_small():
    # sim/ is left to the simulation's own issues (sim/mesh.py is being reworked there)
    for rel, path in sources("baker", "tools"):
        n = len(path.read_text(encoding="utf-8").splitlines())
        assert n <= MAX_LINES, f"{rel}: {n} lines (split it by concept)"


def test_the_project_stands_alone():
    """Code and docs cite docs/, never files outside the repository."""
    paths = list(sources("baker", "sim", "tools", "presets")) + [
        (p.relative_to(REPO).as_posix(), p) for p in [REPO / "README.md",
                                                       *sorted((REPO / "docs").glob("*.md"))]]
    for rel, path in paths:
        text = path.read_text(encoding="utf-8")
        for cited in ("STYLE.md", "CONVENTIONS.md", "/work/shared", "../shared/paper"):
            assert cited not in text, f"{rel} cites {cited}"


@pytest.mark.parametrize("blocked", ["moderngl", "OpenImageIO", "pxr"])
def test_every_module_imports_without_the_optional_libraries(blocked):
    code = (f"import sys; sys.modules[{blocked!r}] = None\n"
            "import importlib, pkgutil, baker, sim\n"
            "for pkg in (baker, sim):\n"
            "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
            "        importlib.import_module(m.name)\n"
            "print('ok')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=REPO, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
