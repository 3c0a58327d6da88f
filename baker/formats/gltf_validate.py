"""Run the Khronos glTF-Validator on a written asset.

The validator is the npm package ``gltf-validator`` (pinned to 2.0.0-dev.3.10 by
``baker/formats/npm/package-lock.json``, which works offline once installed), called
through Node with the package's ``validateBytes``.  For a ``.gltf`` its
``externalResourceFunction`` reads the buffers and images relative to the asset, so they
are validated too (a ``.glb`` carries its own).

Where the package is looked for, first hit wins:

1. ``$CRACKBAKE_GLTF_VALIDATOR`` — the package folder itself, a ``node_modules`` folder
   holding it, or a folder whose ``node_modules`` holds it;
2. the user cache, ``$XDG_CACHE_HOME/crackbake/gltf-validator-<version>`` (default
   ``~/.cache/crackbake/…``).  When it is not there, :func:`validate_gltf` installs it
   there first (:func:`install_validator`: ``npm ci`` from the shipped lock file into a
   temporary folder renamed into place, under a file lock so that parallel processes —
   pytest workers, batch jobs — install it once).  ``crackbake validate --install`` does
   the same ahead of time.

Node and npm are found on ``PATH``; a missing one raises :class:`ValidatorUnavailable`
(a ``RuntimeError``) with a one-line message saying what to install, only when the
validator is needed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from .atomic import folder_via_temp

#: Environment variable naming the validator package (or a folder holding it).
VALIDATOR_ENV = "CRACKBAKE_GLTF_VALIDATOR"
#: The npm package and the version the shipped lock file pins.
VALIDATOR_PACKAGE = "gltf-validator"
VALIDATOR_VERSION = "2.0.0-dev.3.10"
#: Wall-clock limit of one validator run: a few MB validate in about a second.
DEFAULT_TIMEOUT_S = 120.0
#: Wall-clock limit of ``npm ci`` (one 2 MB package from the registry).
INSTALL_TIMEOUT_S = 600.0
_NPM_FILES = ("package.json", "package-lock.json")


class ValidatorUnavailable(RuntimeError):
    """Node, npm or the validator package is missing and cannot be installed; the message
    (one line) says what to install."""


def cache_dir() -> Path:
    """crackbake's user cache folder: ``$XDG_CACHE_HOME/crackbake`` (default
    ``~/.cache/crackbake``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "crackbake"


def install_dir() -> Path:
    """Where :func:`install_validator` puts the pinned package (its ``node_modules``)."""
    return cache_dir() / f"{VALIDATOR_PACKAGE}-{VALIDATOR_VERSION}"


def _package_in(folder: Path) -> Path | None:
    manifest = folder / "package.json"
    if manifest.is_file():
        try:
            name = json.loads(manifest.read_text(encoding="utf-8")).get("name")
        except (OSError, ValueError):
            return None
        if name == VALIDATOR_PACKAGE:
            return folder.resolve()
    return None


def _candidates() -> list[Path]:
    out: list[Path] = []
    env = os.environ.get(VALIDATOR_ENV)
    if env:
        base = Path(env).expanduser()
        out += [base, base / VALIDATOR_PACKAGE, base / "node_modules" / VALIDATOR_PACKAGE]
    out.append(install_dir() / "node_modules" / VALIDATOR_PACKAGE)
    return out


def find_validator(*, install: bool = True) -> Path:
    """The folder of the ``gltf-validator`` npm package (see the module notes), installed
    into the user cache first when missing and ``install`` is true.

    Raises
    ------
    ValidatorUnavailable
        When it is not installed and cannot be (no npm, or ``install`` is false).
    """
    for c in _candidates():
        found = _package_in(c)
        if found is not None:
            return found
    if install:
        return install_validator()
    looked = ", ".join(str(c) for c in _candidates())
    raise ValidatorUnavailable(f"the Khronos glTF validator is not installed (looked in "
                               f"{looked}); run `crackbake validate --install`")


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ValidatorUnavailable(
            f"the Khronos glTF validator needs Node.js and npm: `{name}` is not on PATH "
            f"(install Node.js ≥ 18 with npm, e.g. `apt-get install nodejs npm`)")
    return path


def install_validator() -> Path:
    """Install the pinned validator into :func:`install_dir` (``npm ci`` from the shipped
    lock file) unless it is there; returns the package folder.

    A file lock in :func:`cache_dir` serialises concurrent installs; the package is built
    in a temporary folder and renamed into place (:func:`baker.formats.atomic.folder_via_temp`),
    so a killed install leaves nothing that looks installed.

    Raises
    ------
    ValidatorUnavailable
        When Node or npm is missing, or ``npm ci`` fails (the message gives npm's last line).
    """
    import fcntl

    _tool("node")
    npm = _tool("npm")
    target = install_dir()
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.parent / f".{target.name}.lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)   # released when the file closes
        found = _package_in(target / "node_modules" / VALIDATOR_PACKAGE)
        if found is not None:
            return found
        with folder_via_temp(target) as work:   # a killed install leaves nothing installed
            for name in _NPM_FILES:
                (work / name).write_bytes(files(__package__).joinpath("npm", name).read_bytes())
            try:
                proc = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"],
                                      cwd=work, capture_output=True, text=True,
                                      timeout=INSTALL_TIMEOUT_S, check=False)
            except subprocess.TimeoutExpired:
                raise ValidatorUnavailable(f"installing {VALIDATOR_PACKAGE}@{VALIDATOR_VERSION} "
                                           f"with npm took over {INSTALL_TIMEOUT_S:g} s") from None
            if proc.returncode != 0:
                last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
                raise ValidatorUnavailable(f"npm could not install {VALIDATOR_PACKAGE}@"
                                           f"{VALIDATOR_VERSION} into {target}: {last}")
    found = _package_in(target / "node_modules" / VALIDATOR_PACKAGE)
    if found is None:
        raise ValidatorUnavailable(f"npm ci left no {VALIDATOR_PACKAGE} package in {target}")
    return found


#: The validator's numeric severities (report ``issues.messages[].severity``).
SEVERITIES = {0: "error", 1: "warning", 2: "info", 3: "hint"}

# argv: [node, module folder, asset path].  Prints the report as one JSON document.
_NODE_SCRIPT = r"""
const fs = require("fs");
const path = require("path");
const validator = require(process.argv[1]);
const asset = path.resolve(process.argv[2]);
const folder = path.dirname(asset);
const format = asset.toLowerCase().endsWith(".glb") ? "glb" : "gltf";
validator.validateBytes(new Uint8Array(fs.readFileSync(asset)), {
    uri: path.basename(asset),
    format: format,
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) => new Promise((resolve, reject) => {
        fs.readFile(path.resolve(folder, decodeURIComponent(uri)), (err, data) => {
            if (err) { reject(err.toString()); } else { resolve(new Uint8Array(data)); }
        });
    }),
}).then((report) => {
    process.stdout.write(JSON.stringify(report));
}, (err) => {
    process.stderr.write("validator rejected the asset: " + String(err) + "\n");
    process.exit(2);
});
"""


@dataclass(frozen=True)
class GltfMessage:
    """One validator issue: ``code`` (e.g. ``"ACCESSOR_INVALID_FLOAT"``), ``severity``
    ("error", "warning", "info" or "hint"), ``message`` and the JSON ``pointer`` to the
    object concerned ("" when the validator gives none)."""

    code: str
    severity: str
    message: str
    pointer: str = ""

    def __str__(self) -> str:
        where = f" at {self.pointer}" if self.pointer else ""
        return f"{self.severity.upper()} {self.code}{where}: {self.message}"


@dataclass(frozen=True)
class GltfReport:
    """The validator's verdict on one asset.

    Attributes
    ----------
    path : the validated file.
    errors, warnings, infos, hints : issue counts by severity.
    messages : every issue (the run asks for no limit), in the validator's order.
    validator_version : the validator's own version string.
    info : the report's ``info`` object (counts of draw calls, primitives, resources, …).
    """

    path: Path
    errors: int
    warnings: int
    infos: int
    hints: int
    messages: list[GltfMessage] = field(default_factory=list)
    validator_version: str = ""
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the validator found no error."""
        return self.errors == 0

    def format(self) -> str:
        """A readable summary: the counts, then one line per message."""
        head = (f"{self.path}: {self.errors} errors, {self.warnings} warnings, "
                f"{self.infos} infos, {self.hints} hints (glTF-Validator "
                f"{self.validator_version})")
        return "\n".join([head, *(f"  {m}" for m in self.messages)])


def validate_gltf(path, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> GltfReport:
    """Validate a ``.gltf`` or ``.glb`` file with the Khronos glTF-Validator.

    Parameters
    ----------
    path : str or os.PathLike
        The asset; a ``.gltf``'s buffers and images are read relative to its folder.
    timeout_s : float, optional
        Wall-clock limit of the Node process in seconds.

    Returns
    -------
    GltfReport
        Counts and every message; an asset the validator cannot parse at all is reported
        by the validator itself as errors, not raised.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ValidatorUnavailable
        When Node or npm is missing or the validator cannot be installed (the message
        says what to install).
    RuntimeError
        When the validator process fails or times out.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such glTF file to validate")
    node = _tool("node")
    module = find_validator()
    try:
        proc = subprocess.run([node, "-e", _NODE_SCRIPT, str(module), str(path.resolve())],
                              capture_output=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"{path}: the glTF validator did not finish within "
                           f"{timeout_s:g} s") from exc
    if proc.returncode != 0:
        raise RuntimeError(f"{path}: the glTF validator failed (exit {proc.returncode}): "
                           f"{proc.stderr.decode('utf-8', 'replace').strip()}")
    try:
        report = json.loads(proc.stdout)
    except ValueError as exc:
        raise RuntimeError(f"{path}: the glTF validator printed no JSON report: "
                           f"{proc.stdout[:200]!r}") from exc
    return _parse_report(path, report)


def _parse_report(path: Path, report: dict) -> GltfReport:
    issues = report.get("issues", {})
    messages = [GltfMessage(code=str(m.get("code", "")),
                            severity=SEVERITIES.get(m.get("severity"), str(m.get("severity"))),
                            message=str(m.get("message", "")),
                            pointer=str(m.get("pointer", "")))
                for m in issues.get("messages", [])]
    return GltfReport(path=path,
                      errors=int(issues.get("numErrors", 0)),
                      warnings=int(issues.get("numWarnings", 0)),
                      infos=int(issues.get("numInfos", 0)),
                      hints=int(issues.get("numHints", 0)),
                      messages=messages,
                      validator_version=str(report.get("validatorVersion", "")),
                      info=dict(report.get("info", {})))
