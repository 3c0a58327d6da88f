"""CI runs everything: ``.ci/run`` installs what the tests use or fails, then runs exactly the
README's test command with ``CRACKBAKE_REQUIRE_ALL=1``, under which an environment skip
(:func:`conftest.require`, or any other skip) fails the test; a plain run still skips with
the reason."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from conftest import REPO, REQUIRE_ALL

CI_RUN = REPO / ".ci" / "run"
#: What .ci/run installs when the command is missing (command → Debian package).
TOOLS = {"godot3-server": "godot3-server", "chromium": "chromium", "node": "nodejs",
         "npm": "npm"}


def readme_test_command() -> str:
    text = (REPO / "README.md").read_text()
    block = text[text.index("```bash\n") + 8:].split("```", 1)[0]
    (line,) = [ln for ln in block.splitlines() if "pytest" in ln]
    return line.strip()


def test_ci_runs_the_readme_command_with_every_skip_a_failure():
    lines = [ln.strip() for ln in CI_RUN.read_text().splitlines() if ln.strip()]
    assert readme_test_command() == 'pip install -e ".[test]" && python -m pytest -q'
    assert lines[-1] == readme_test_command()
    assert f"export {REQUIRE_ALL}=1" in lines[:-1]
    assert "set -euo pipefail" in lines


def fake_path(tmp_path: Path, *, apt_ok: bool, present: tuple[str, ...],
              installs: tuple[str, ...] = ()) -> dict:
    """An environment whose PATH holds only stubs: ``apt-get`` (succeeds when ``apt_ok``,
    then puts the commands ``installs`` on PATH), the commands ``present``, and ``pip`` /
    ``python`` that record their arguments and $CRACKBAKE_REQUIRE_ALL in ``calls``."""
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    calls = tmp_path / "calls"

    def stub(name: str, body: str) -> None:
        (bin_ / name).write_text(f"#!/bin/bash\n{body}\n")
        (bin_ / name).chmod(0o755)

    made = "".join(f'printf "#!/bin/bash\\n" > {bin_}/{c}; chmod +x {bin_}/{c}; '
                   for c in installs)
    stub("apt-get", f"{made}exit 0" if apt_ok else "echo 'E: no network' >&2; exit 100")
    for c in present:
        stub(c, "exit 0")
    for c in ("pip", "python"):
        stub(c, f'echo "{c} $* {REQUIRE_ALL}=${REQUIRE_ALL}" >> {calls}')
    os.symlink("/usr/bin/dirname", bin_ / "dirname")
    return {"PATH": str(bin_), "HOME": str(tmp_path)}


def run_ci(env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(["/bin/bash", str(CI_RUN)], env=env, capture_output=True, text=True,
                          timeout=60, check=False)


def test_ci_fails_when_an_install_fails(tmp_path):
    env = fake_path(tmp_path, apt_ok=False, present=("node",))
    done = run_ci(env)
    assert done.returncode != 0
    assert "could not install godot3-server chromium npm" in done.stderr
    assert not (tmp_path / "calls").exists(), "the tests ran after a failed install"


def test_ci_fails_when_an_install_leaves_a_tool_missing(tmp_path):
    env = fake_path(tmp_path, apt_ok=True, present=("node", "npm"), installs=("chromium",))
    done = run_ci(env)
    assert done.returncode != 0
    assert "godot3-server is still not on PATH" in done.stderr
    assert not (tmp_path / "calls").exists()


def test_ci_installs_what_is_missing_then_runs_the_tests_requiring_all(tmp_path):
    env = fake_path(tmp_path, apt_ok=True, present=("node", "npm"),
                    installs=("godot3-server", "chromium"))
    done = run_ci(env)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "calls").read_text().splitlines() == [
        f'pip install -e .[test] {REQUIRE_ALL}=1', f"python -m pytest -q {REQUIRE_ALL}=1"]
    assert set(TOOLS) == {p.name for p in (tmp_path / "bin").iterdir()} - {
        "apt-get", "pip", "python", "dirname"}


PROBE = '''
import pytest
from conftest import require, require_tool


def test_needs_a_tool():
    require_tool("crackbake-no-such-tool", "the probe needs it")


def test_needs_a_file():
    require(None, "probe data is absent (see the probe's README)")


@pytest.mark.skipif(True, reason="a bare skipif marker")
def test_bare_skipif():
    pass


def test_has_what_it_needs():
    assert require("here", "never shown") == "here"
'''


def run_probe(tmp_path: Path, require_all: str | None) -> subprocess.CompletedProcess:
    (tmp_path / "test_probe.py").write_text(PROBE)
    env = {k: v for k, v in os.environ.items() if k != REQUIRE_ALL}
    if require_all is not None:
        env[REQUIRE_ALL] = require_all
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "tests")])
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rsf", "-p", "conftest",
                           "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                           str(tmp_path / "test_probe.py")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
                          check=False)


def test_a_plain_run_skips_with_the_reason(tmp_path):
    for value in (None, "0"):
        done = run_probe(tmp_path, value)
        assert done.returncode == 0, done.stdout
        assert "1 passed, 3 skipped" in done.stdout
        assert "`crackbake-no-such-tool` is not on PATH: the probe needs it" in done.stdout
        assert "probe data is absent (see the probe's README)" in done.stdout


def test_require_all_turns_every_skip_into_a_failure(tmp_path):
    done = run_probe(tmp_path, "1")
    assert done.returncode == 1, done.stdout
    # a skipif marker skips in the test's setup, so pytest counts its failure as an error
    assert "2 failed, 1 passed, 1 error" in done.stdout
    for reason in ("`crackbake-no-such-tool` is not on PATH", "probe data is absent",
                   "a bare skipif marker"):
        assert reason in done.stdout, reason
    assert f"{REQUIRE_ALL}=1" in done.stdout


def test_no_test_importorskips_a_dependency():
    """Declared dependencies are imported plainly: a missing one is a broken install, not a
    reason to skip."""
    offenders = [p.relative_to(REPO).as_posix() for p in sorted((REPO / "tests").rglob("*.py"))
                 if "importorskip(" in p.read_text() and p.name != "test_ci.py"]
    assert not offenders
