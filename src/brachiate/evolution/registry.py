"""The algorithms of `evolution`, built from their declarations: one module of `evolution.algorithms` each.

An algorithm is a class (an `evolution.algorithms.base.Algorithm`) decorated with `register`, which
declares

- ``name``: its config name (``algorithm = "..."``, ``--algorithm``);
- ``order``: its place in every list of the algorithms (the CLI's choices, the config's messages, the
  crash tests): ascending, the name breaking ties;
- ``settings``: the sections of the config (`config.SECTIONS`) that it reads beyond those every
  algorithm reads (`config.SHARED_SECTIONS`); a config that sets one of another algorithm's is refused
  (`config.algorithm_settings`, which checks the names).

The modules are found by `pkgutil` in the package `brachiate.evolution.algorithms` and imported on the first
question asked of the registry, so that `config` (which the algorithms import) can ask without importing
them itself; this module imports nothing of brachiate, so both may import it. Adding an algorithm is one
new module in that package: the CLI's choices, the config's validation, the settings' owners and the crash
tests' list follow from it (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import pkgutil

#: The package whose modules are the algorithms.
PACKAGE = __name__.rpartition(".")[0] + ".algorithms"

_DECLARED: dict[str, type] = {}
_found = False


class RegistryError(RuntimeError):
    """An algorithm's declaration is wrong (a programming error, not bad input)."""


def register(cls: type) -> type:
    """Class decorator: enter the algorithm `cls` in the registry under its declared ``name``."""
    name, order, settings = getattr(cls, "name", None), getattr(cls, "order", None), getattr(cls, "settings", None)
    if not isinstance(name, str) or not name.isidentifier() or not name.islower():
        raise RegistryError(f"{cls.__qualname__} declares no algorithm name (a lower-case identifier): {name!r}")
    if name in _DECLARED and _DECLARED[name] is not cls:
        raise RegistryError(f"algorithm {name!r} is declared twice: {_DECLARED[name].__qualname__}, {cls.__qualname__}")
    if not isinstance(order, int) or isinstance(order, bool):
        raise RegistryError(f"algorithm {name!r} declares no integer order: {order!r}")
    if not isinstance(settings, tuple) or not all(isinstance(s, str) for s in settings):
        raise RegistryError(f"algorithm {name!r}: settings must be a tuple of section names, got {settings!r}")
    _DECLARED[name] = cls
    return cls


def _find() -> None:
    global _found
    if _found:
        return
    package = importlib.import_module(PACKAGE)
    for module in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"{PACKAGE}.{module.name}")
    _found = True


def classes() -> dict[str, type]:
    """Every algorithm by its name, in the declared order."""
    _find()
    return dict(sorted(_DECLARED.items(), key=lambda item: (item[1].order, item[0])))


def names() -> tuple[str, ...]:
    """Every algorithm's name, in the declared order."""
    return tuple(classes())

