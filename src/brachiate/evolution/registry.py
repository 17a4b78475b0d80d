"""The algorithms of `evolution`, built from their declarations: one module of `evolution.algorithms` each.

An algorithm is a class (an `evolution.algorithms.base.Algorithm`) decorated with `register`, which
declares

- ``name``: its config name (``algorithm = "..."``, ``--algorithm``);
- ``order``: its place in every list of the algorithms (the CLI's choices, the config's messages, the
  crash tests): ascending, the name breaking ties;
- ``settings``: the sections of the config (`config.SECTIONS`) that it reads beyond those every
  algorithm reads (`config.SHARED_SECTIONS`); a config that sets one of another algorithm's is refused
  (`config.algorithm_settings`, which checks the names);
- ``options`` (optional, inherited): the sections of options it brings, by name: a frozen dataclass each,
  whose fields (with their defaults, units and meanings) are the section's keys and whose ``check_options``
  raises ValueError naming the key that is out of range. Each is one of its ``settings``; `config` makes
  them sections of `EvolveConfig` (`sections`, in the algorithms' order), validates and writes them;
- ``needs`` (optional): the modules it imports that the package does not require, each with what to
  install (``{"cma": "'cma>=4,<5' (or brachiate[study])"}``); a config that names it without them is refused.

The modules are found by `pkgutil` in the package `brachiate.evolution.algorithms` and imported on the first
question asked of the registry; `config` asks for the `sections` when it is imported, so the algorithms'
modules import `config` only for type hints (under ``TYPE_CHECKING``). This module imports nothing of
brachiate, so both may import it. Adding an algorithm, options included, is one new module in that
package: the CLI's choices, the config's sections and validation, the settings' owners and the crash
tests' list follow from it (docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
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
    options = getattr(cls, "options", {})
    if not isinstance(options, dict):
        raise RegistryError(f"algorithm {name!r}: options must be a dict of sections by name, got {options!r}")
    for section, kind in options.items():
        if section not in settings:
            raise RegistryError(f"algorithm {name!r} brings the options of [{section}] but does not read them "
                                f"(its settings: {', '.join(settings) or 'none'})")
        if not (isinstance(kind, type) and dataclasses.is_dataclass(kind) and kind.__dataclass_params__.frozen
                and callable(getattr(kind, "check_options", None))):
            raise RegistryError(f"algorithm {name!r}: the options of [{section}] must be a frozen dataclass with "
                                f"a check_options method, got {kind!r}")
        for other in _DECLARED.values():
            if getattr(other, "options", {}).get(section, kind) is not kind:
                raise RegistryError(f"[{section}] is declared twice: by {other.name!r} and {name!r}, "
                                    "as two dataclasses")
    needs = getattr(cls, "needs", {})
    if not isinstance(needs, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in needs.items()):
        raise RegistryError(f"algorithm {name!r}: needs must be a dict of module names to what installs them, "
                            f"got {needs!r}")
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



def sections() -> dict[str, type]:
    """The sections of the algorithms' own options, by name, each its dataclass (``options``), in the order
    of the first algorithm that brings it (that of config.toml)."""
    found: dict[str, type] = {}
    for cls in classes().values():
        for section, kind in getattr(cls, "options", {}).items():
            found.setdefault(section, kind)
    return found
