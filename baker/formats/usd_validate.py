"""Validate a USD asset with ``pxr.UsdValidation`` (usd-core 26.x).

usd-core ships no ``usdchecker`` command and the Python ``ComplianceChecker`` is gone; the
validation framework replaces both.  :func:`validate_usd` runs every registered validator
(``ValidationRegistry().GetOrLoadAllValidators()``: stage metadata, missing references,
usdz layout, UsdShade / UsdGeom / UsdSkel / UsdPhysics rules, …) on the composed stage and
sorts what they report into errors and warnings; ``Info`` results are dropped.  Messages are
sorted, because validators run in parallel and report in no fixed order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class UsdReport:
    """What UsdValidation reported: ``"<validator>: <message> (at <sites>)"`` strings."""

    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when no validator reported an error."""
        return not self.errors


def _describe(error) -> str:
    validator = error.GetValidator()
    name = validator.GetMetadata().name if validator is not None else error.GetName()
    sites = []
    for site in error.GetSites():
        if site.IsPrim():
            sites.append(str(site.GetPrim().GetPath()))
        elif site.IsProperty():
            sites.append(str(site.GetProperty().GetPath()))
        elif site.GetLayer():
            sites.append(site.GetLayer().identifier)
    where = f" (at {', '.join(sites)})" if sites else ""
    return f"{name}: {error.GetMessage()}{where}"


def validate_usd(path) -> UsdReport:
    """Run all registered UsdValidation validators on the stage at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.usda``, ``.usdc``, ``.usd`` or ``.usdz`` file.

    Returns
    -------
    UsdReport
        ``errors`` (ValidationErrorType.Error) and ``warnings`` (Warn), each sorted.  A stage
        that cannot be opened gives one error naming why.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ImportError
        When usd-core is not installed.
    """
    try:
        from pxr import Tf, Usd, UsdValidation
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError('validating USD needs usd-core: pip install "usd-core>=26.8,<27"') \
            from exc
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"path: {str(p)!r} does not exist")
    try:
        stage = Usd.Stage.Open(str(p))
    except Tf.ErrorException as exc:
        return UsdReport(errors=[f"open: {exc}".strip()])
    if stage is None:
        return UsdReport(errors=[f"open: could not open {str(p)!r} as a USD stage"])
    # a layer still held in Sdf's registry from an earlier open would be validated as it
    # was then: re-read whatever changed on disk
    stage.Reload()
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    results = UsdValidation.ValidationContext(validators).Validate(stage)
    errors, warnings = [], []
    for result in results:
        if result.HasNoError():
            continue
        kind = result.GetType()
        if kind == UsdValidation.ValidationErrorType.Error:
            errors.append(_describe(result))
        elif kind == UsdValidation.ValidationErrorType.Warn:
            warnings.append(_describe(result))
    return UsdReport(errors=sorted(errors), warnings=sorted(warnings))
