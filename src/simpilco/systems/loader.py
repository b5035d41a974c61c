"""Loading a user's system factory from ``file.py:factory`` or ``package.module:factory``.

``simpilco learn --system my_robot.py:make_system --set mass=1.2`` calls
``make_system(mass=1.2)`` from ``my_robot.py``; the factory returns a
:class:`~simpilco.systems.UserSystem` (or a built-in
:class:`~simpilco.systems.System`). A file is imported once per path.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any

from simpilco.errors import ConfigError
from simpilco.systems.custom import UserSystem
from simpilco.systems.system import System
from simpilco.systems.user_rollout import first_line

__all__ = ["is_user_spec", "load_user_system", "looks_like_a_file", "missing_factory_error"]


def is_user_spec(name: str) -> bool:
    """Whether ``name`` has the ``file.py:factory`` / ``module:factory`` form."""
    head, sep, tail = name.rpartition(":")
    return bool(sep and head and tail)


def looks_like_a_file(name: str) -> bool:
    """Whether ``name`` is a Python file given without its ``:factory``."""
    return name.endswith(".py") or (Path(name).expanduser().suffix == "" and Path(name).is_file())


def missing_factory_error(name: str) -> ConfigError:
    """The error for ``--system FILE.py`` without ``:FACTORY``, naming the file's functions."""
    hint = ""
    if Path(name).expanduser().is_file():
        module, _ = _load_module(name, name)
        functions = sorted(
            n
            for n, v in vars(module).items()
            if inspect.isfunction(v) and v.__module__ == module.__name__ and not n.startswith("_")
        )
        if functions:
            likely = next((f for f in functions if "system" in f), functions[0])
            hint = f"; its functions: {', '.join(functions)} (e.g. {name}:{likely})"
    return ConfigError(
        f"--system {name} names a file but not its factory: give it as FILE.py:FACTORY, the "
        f"function that returns the system{hint}"
    )


def _load_module(target: str, spec: str) -> tuple[Any, str]:
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser().resolve()
        if not path.is_file():
            raise ConfigError(
                f"system file {target} not found (from --system {spec!r}; a relative path is "
                f"relative to the working directory, here {Path.cwd()})"
            )
        module_name = f"simpilco_user_{path.stem}_{abs(hash(str(path))):x}"
        if module_name in sys.modules:
            return sys.modules[module_name], str(path)
        loader = importlib.util.spec_from_file_location(module_name, path)
        if loader is None or loader.loader is None:
            raise ConfigError(f"cannot import {path} as Python (from --system {spec!r})")
        module = importlib.util.module_from_spec(loader)
        sys.modules[module_name] = module
        if str(path.parent) not in sys.path:  # as `python file.py` would: modules beside it
            sys.path.insert(0, str(path.parent))
        try:
            loader.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[module_name]
            raise ConfigError(f"importing {path} failed: {first_line(exc)}") from exc
        return module, str(path)
    try:
        return importlib.import_module(target), ""
    except ImportError as exc:
        raise ConfigError(
            f"cannot import module {target!r} (from --system {spec!r}): {first_line(exc)}"
        ) from exc


def load_user_system(spec: str, **overrides: Any) -> UserSystem | System:
    """Call the factory named by ``spec`` with ``overrides`` and return its system.

    Args:
        spec: ``"path/to/file.py:factory"`` or ``"package.module:factory"``.
        **overrides: keyword arguments for the factory (``--set FIELD=VALUE``).

    Returns:
        the :class:`UserSystem` (or built-in ``System``) the factory returned;
        a :class:`UserSystem` remembers ``spec`` in its :attr:`~UserSystem.config`.

    Raises:
        ConfigError: the file or module cannot be imported, has no such
            factory, the factory rejects the overrides, raises, or returns
            something else than a system.
    """
    target, _, attr = spec.rpartition(":")
    module, source = _load_module(target, spec)
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(
            f"{target} has no callable {attr!r}; define `def {attr}(**overrides)` returning "
            "a simpilco.systems.UserSystem"
        )
    try:
        inspect.signature(factory).bind(**overrides)
    except TypeError as exc:
        params = ", ".join(inspect.signature(factory).parameters) or "none"
        raise ConfigError(
            f"{attr} does not accept {', '.join(sorted(overrides))} ({exc}); its parameters: "
            f"{params}"
        ) from None
    try:
        system = factory(**overrides)
    except ConfigError:
        raise
    except Exception as exc:
        call = ", ".join(f"{k}={v!r}" for k, v in sorted(overrides.items()))
        raise ConfigError(
            f"{attr}({call}) raised {first_line(exc)} (the factory in {target}; --set gives "
            f"its arguments)"
        ) from exc
    if isinstance(system, UserSystem):
        return system.loaded_as(spec, source, overrides)
    if isinstance(system, System):
        return system
    raise ConfigError(
        f"{spec} must return a simpilco.systems.UserSystem, got {type(system).__name__}"
    )
