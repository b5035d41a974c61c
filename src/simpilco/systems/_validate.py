"""Checks shared by the system configurations.

Each helper takes the config instance, the field name and a human label
(``"stiffness k"``), normalises the value in place (frozen dataclasses are
written through ``object.__setattr__``) and raises
:class:`~simpilco.errors.ConfigError` naming the field and its allowed range.
"""

from __future__ import annotations

import math
import numbers
import operator

from simpilco.errors import ConfigError

__all__ = ["check_common", "check_int", "check_real", "check_vector"]


def _as_float(label: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{label} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"{label} must be finite, got {out!r}")
    return out


def check_real(
    cfg: object,
    name: str,
    label: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    bound_text: str | None = None,
) -> float:
    """Normalise ``cfg.name`` to a finite float and check ``gt``/``ge``/``lt`` bounds.

    ``bound_text`` replaces the printed bound (for bounds that are other
    fields, such as ``"dt = 0.1 (at least one control step)"``).
    """
    value = _as_float(label, getattr(cfg, name))
    for op, bound, holds in (
        (">", gt, operator.gt),
        (">=", ge, operator.ge),
        ("<", lt, operator.lt),
    ):
        if bound is not None and not holds(value, bound):
            shown = bound_text or f"{bound:g}"
            raise ConfigError(f"{label} must be {op} {shown}, got {value!r}")
    object.__setattr__(cfg, name, value)
    return value


def check_int(cfg: object, name: str, label: str, *, ge: int) -> int:
    """Normalise ``cfg.name`` to an ``int`` that is at least ``ge``."""
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{label} must be an integer >= {ge}, got {value!r}")
    if value < ge:
        raise ConfigError(f"{label} must be an integer >= {ge}, got {value!r}")
    object.__setattr__(cfg, name, int(value))
    return int(value)


def check_vector(
    cfg: object, name: str, label: str, *, dim: int, ge: float | None = None, scalar_ok: bool
) -> float | tuple[float, ...]:
    """Normalise ``cfg.name`` to a tuple of ``dim`` finite floats (or one float).

    With ``scalar_ok`` a single number is kept as a float (it applies to every
    coordinate); otherwise exactly ``dim`` numbers are required.
    """
    value = getattr(cfg, name)
    if scalar_ok and isinstance(value, numbers.Real) and not isinstance(value, bool):
        out: float | tuple[float, ...] = _as_float(label, value)
        items: tuple[float, ...] = (out,)
    else:
        try:
            seq = tuple(value)  # type: ignore[arg-type]
        except TypeError:
            what = "a number or " if scalar_ok else ""
            raise ConfigError(
                f"{label} must be {what}a sequence of {dim} numbers, got {value!r}"
            ) from None
        if len(seq) != dim:
            raise ConfigError(f"{label} must have {dim} entries, got {len(seq)}: {value!r}")
        items = tuple(_as_float(label, v) for v in seq)
        out = items
    if ge is not None and any(v < ge for v in items):
        raise ConfigError(f"{label} must be >= {ge!r} in every coordinate, got {value!r}")
    object.__setattr__(cfg, name, out)
    return out


def check_common(cfg: object, dim: int) -> None:
    """Checks that every system configuration shares (see the config docstrings)."""
    check_real(cfg, "k", "stiffness k", ge=0.0)
    dt = check_real(cfg, "dt", "control period dt", gt=0.0)
    check_real(
        cfg,
        "duration",
        "duration",
        ge=dt,
        bound_text=f"dt = {dt:g} (a horizon of at least one control step)",
    )
    check_real(cfg, "u_max", "control limit u_max", gt=0.0)
    check_vector(cfg, "init_mean", "initial-state mean init_mean", dim=dim, scalar_ok=False)
    check_vector(cfg, "init_std", "initial-state std init_std", dim=dim, ge=0.0, scalar_ok=True)
    check_real(cfg, "noise_std", "measurement-noise std noise_std", ge=0.0)
    check_int(cfg, "substeps", "RK4 sub-steps per control period substeps", ge=1)
