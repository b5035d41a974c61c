"""Range checks of every system description, in one place.

Each check takes a human label that names the field (``"stiffness k"``,
``"dt (control period, s)"``) and the raw value, and returns the value
normalised (a ``float``, an ``int``, a read-only NumPy array, a tuple). On a
value outside its range it raises :class:`~simpilco.errors.ConfigError`
whose message names the field and the allowed range, e.g.
``stiffness k must be >= 0, got -1.0``.

The built-in configurations (frozen dataclasses) normalise their fields in
place with the ``check_*`` forms, which write the checked value back through
``object.__setattr__``.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Sequence

import numpy as np

from simpilco.errors import ConfigError

__all__ = [
    "check_common",
    "check_int",
    "check_real",
    "check_spread",
    "check_vector",
    "indices",
    "integer",
    "labels",
    "limits",
    "nonzero",
    "real",
    "spread",
    "text",
    "vector",
]


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def real(
    label: str,
    value: object,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    bound_text: str | None = None,
) -> float:
    """``value`` as a finite float with ``value > gt``, ``>= ge`` and ``< lt`` (those given).

    ``bound_text`` replaces the printed bound (for bounds that are other
    fields, such as ``"dt = 0.1 (at least one control step)"``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{label} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"{label} must be finite, got {out!r}")
    for op, bound, holds in (
        (">", gt, operator.gt),
        (">=", ge, operator.ge),
        ("<", lt, operator.lt),
    ):
        if bound is not None and not holds(out, bound):
            shown = bound_text or f"{bound:g}"
            raise ConfigError(f"{label} must be {op} {shown}, got {out!r}")
    return out


def integer(label: str, value: object, *, ge: int) -> int:
    """``value`` as an ``int`` (not a bool) that is at least ``ge``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < ge:
        raise ConfigError(f"{label} must be an integer >= {ge}, got {value!r}")
    return int(value)


def _floats(label: str, value: object) -> np.ndarray:
    """``value`` as a float array, refusing anything that is not made of real numbers."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raw = np.asarray(None)
    if raw.dtype.kind not in "fiu":
        raise ConfigError(f"{label} must be real numbers, got {value!r}")
    return np.array(raw, dtype=float)


def vector(label: str, value: object, dim: int | None = None) -> np.ndarray:
    """``value`` as a read-only finite 1-D float array; of shape ``(dim,)`` given ``dim``."""
    arr = _floats(label, value)
    if dim is None and arr.ndim != 1:
        raise ConfigError(f"{label} must have shape one-dimensional, got shape {arr.shape}")
    if dim is not None and arr.shape != (dim,):
        raise ConfigError(f"{label} must have {dim} entries, got shape {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{label} must be finite, got {value!r}")
    return _readonly(arr)


def _per_coordinate(label: str, value: object, dim: int) -> np.ndarray:
    """A number (broadcast to every coordinate) or ``dim`` numbers, as floats; NaN where
    ``value`` is not numeric, so the caller's range check rejects it with its own message."""
    try:
        arr = _floats(label, value)
    except ConfigError:
        arr = np.array([np.nan])
    return np.full(dim, float(arr)) if arr.ndim == 0 else arr


def spread(label: str, value: object, dim: int, *, ge: float) -> np.ndarray:
    """A number or ``dim`` numbers, each finite and ``>= ge``, as a read-only ``(dim,)`` array.

    A single number applies to every coordinate.
    """
    arr = _per_coordinate(label, value, dim)
    if arr.shape != (dim,) or not (np.all(np.isfinite(arr)) and np.all(arr >= ge)):
        raise ConfigError(
            f"{label} must be >= {ge:g} and finite (a number or ({dim},)), got {value!r}"
        )
    return _readonly(arr)


def limits(label: str, value: object, dim: int) -> np.ndarray:
    """Bounds ``> 0`` on ``|x_i|`` (``inf``: unbounded), a number or ``(dim,)``, read-only."""
    arr = _per_coordinate(label, value, dim)
    if arr.shape != (dim,) or np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ConfigError(
            f"{label} must be > 0 (inf: unbounded), a number or ({dim},), got {value!r}"
        )
    return _readonly(arr)


def nonzero(label: str, value: object) -> np.ndarray:
    """A number or a 1-D vector of finite non-zero numbers, as a read-only 1-D array."""
    try:
        arr = np.atleast_1d(_floats(label, value))
    except ConfigError:
        arr = np.array([np.nan])
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr == 0):
        raise ConfigError(f"{label} must be finite and non-zero, got {value!r}")
    return _readonly(arr)


def indices(label: str, value: Sequence[object], dim: int) -> tuple[int, ...]:
    """Distinct integers in ``[0, dim)``, as a tuple."""
    items = tuple(value)
    if len(set(items)) != len(items) or not all(
        isinstance(a, numbers.Integral) and not isinstance(a, bool) and 0 <= a < dim for a in items
    ):
        raise ConfigError(f"{label} must be distinct integers in [0, {dim}), got {value!r}")
    return tuple(int(a) for a in items)


def labels(label: str, value: Sequence[object] | None, n: int, prefix: str) -> tuple[str, ...]:
    """``n`` names as strings; ``None`` gives ``prefix0, prefix1, ...``."""
    if value is None:
        return tuple(f"{prefix}{i}" for i in range(n))
    names = tuple(str(s) for s in value)
    if len(names) != n:
        raise ConfigError(f"{label} must have {n} entries, got {len(names)}")
    return names


def text(label: str, value: object) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{label} must be a non-empty string, got {value!r}")
    return value


# ---- in place, on a frozen configuration ------------------------------------------------


def check_real(cfg: object, name: str, label: str, **bounds) -> float:
    """:func:`real` on ``cfg.name``, written back."""
    value = real(label, getattr(cfg, name), **bounds)
    object.__setattr__(cfg, name, value)
    return value


def check_int(cfg: object, name: str, label: str, *, ge: int) -> int:
    """:func:`integer` on ``cfg.name``, written back."""
    value = integer(label, getattr(cfg, name), ge=ge)
    object.__setattr__(cfg, name, value)
    return value


def check_vector(cfg: object, name: str, label: str, *, dim: int) -> tuple[float, ...]:
    """:func:`vector` on ``cfg.name``, written back as a tuple of floats."""
    value = tuple(float(v) for v in vector(label, getattr(cfg, name), dim))
    object.__setattr__(cfg, name, value)
    return value


def check_spread(
    cfg: object, name: str, label: str, *, dim: int, ge: float
) -> float | tuple[float, ...]:
    """:func:`spread` on ``cfg.name``, written back as one float (given one) or a tuple."""
    raw = getattr(cfg, name)
    arr = spread(label, raw, dim, ge=ge)
    value = float(arr[0]) if np.ndim(raw) == 0 else tuple(float(v) for v in arr)
    object.__setattr__(cfg, name, value)
    return value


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
    check_vector(cfg, "init_mean", "initial-state mean init_mean", dim=dim)
    check_spread(cfg, "init_std", "initial-state std init_std", dim=dim, ge=0.0)
    check_real(cfg, "noise_std", "measurement-noise std noise_std", ge=0.0)
    check_int(cfg, "substeps", "RK4 sub-steps per control period substeps", ge=1)
