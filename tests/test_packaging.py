"""The distribution: a built wheel holds every preset file and every data file the code
reads at run time, so a non-editable install works anywhere (built with pip, as a user
would; needs the package registry for the build backend)."""

from __future__ import annotations

import subprocess
import sys
import zipfile

from conftest import REPO


def test_wheel_contains_every_preset_and_data_file(tmp_path):
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(tmp_path), str(REPO)], capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    (wheel,) = tmp_path.glob("crackbake-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    data = [p for p in (REPO / "presets").iterdir() if p.is_file()]
    data += sorted((REPO / "baker" / "formats" / "npm").glob("*.json"))
    data += sorted((REPO / "baker" / "app" / "preview" / "shaders").iterdir())
    missing = [p.relative_to(REPO).as_posix() for p in data
               if p.relative_to(REPO).as_posix() not in names and p.suffix != ".pyc"]
    assert not missing, f"not in the wheel: {missing}"
    assert {"sim/__init__.py", "baker/app/cli.py", "presets/__init__.py"} <= names
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "crackbake = baker.app.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
    assert not any(n.startswith("tests/") or n.startswith("tools/") for n in names)
