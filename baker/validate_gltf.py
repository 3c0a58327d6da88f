"""Run the Khronos glTF-Validator on a written asset.

The validator is the npm package ``gltf-validator`` (pinned to 2.0.0-dev.3.10 in
``tools/npm/package.json``, which works offline), called through Node with the package's
``validateBytes``.  For a ``.gltf`` its ``externalResourceFunction`` reads the buffers and
images relative to the asset, so they are validated too (a ``.glb`` carries its own).

Where the package is looked for, first hit wins:

1. ``$CRACKBAKE_GLTF_VALIDATOR`` — the package folder itself, a ``node_modules`` folder
   holding it, or a folder whose ``node_modules`` holds it;
2. ``tools/npm/node_modules/gltf-validator`` of this repository (``baker/../tools/npm``),
   installed with ``(cd tools/npm && npm ci)``.

Node is found on ``PATH``.  Either missing raises :class:`RuntimeError` saying how to
install it, only when :func:`validate_gltf` is called (STYLE.md §4).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

#: Environment variable naming the validator package (or a folder holding it).
VALIDATOR_ENV = "CRACKBAKE_GLTF_VALIDATOR"
#: The npm package and the version ``tools/npm`` pins.
VALIDATOR_PACKAGE = "gltf-validator"
VALIDATOR_VERSION = "2.0.0-dev.3.10"
#: Wall-clock limit of one validator run: a few MB validate in about a second.
DEFAULT_TIMEOUT_S = 120.0

_REPO_NPM = Path(__file__).resolve().parent.parent / "tools" / "npm"
_INSTALL_HINT = (f"install it with `(cd {_REPO_NPM} && npm ci --no-audit --no-fund)` "
                 f"(npm package {VALIDATOR_PACKAGE}@{VALIDATOR_VERSION}), or point "
                 f"${VALIDATOR_ENV} at an installed {VALIDATOR_PACKAGE} package folder")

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


def find_validator() -> Path:
    """The folder of the installed ``gltf-validator`` npm package (see module notes).

    Raises
    ------
    RuntimeError
        When neither ``$CRACKBAKE_GLTF_VALIDATOR`` nor ``tools/npm`` holds the package.
    """
    candidates: list[Path] = []
    env = os.environ.get(VALIDATOR_ENV)
    if env:
        base = Path(env).expanduser()
        candidates += [base, base / VALIDATOR_PACKAGE, base / "node_modules" / VALIDATOR_PACKAGE]
    candidates.append(_REPO_NPM / "node_modules" / VALIDATOR_PACKAGE)
    for c in candidates:
        manifest = c / "package.json"
        if manifest.is_file():
            try:
                name = json.loads(manifest.read_text(encoding="utf-8")).get("name")
            except (OSError, ValueError):
                continue
            if name == VALIDATOR_PACKAGE:
                return c.resolve()
    looked = ", ".join(str(c) for c in candidates)
    raise RuntimeError(f"the Khronos glTF validator is not installed (looked in {looked}); "
                       f"{_INSTALL_HINT}")


def find_node() -> str:
    """Path of the ``node`` executable.

    Raises
    ------
    RuntimeError
        When Node.js is not on ``PATH``.
    """
    node = shutil.which("node")
    if node is None:
        raise RuntimeError("the glTF validator needs Node.js: `node` is not on PATH "
                           "(install Node.js ≥ 18, then " + _INSTALL_HINT + ")")
    return node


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
    RuntimeError
        When Node or the validator package is missing (the message says how to install
        it), or the validator process fails or times out.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such glTF file to validate")
    node = find_node()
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
