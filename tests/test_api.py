"""The Python API speaks for itself: `brachiate.evolve` is the entry point (a function) and
`brachiate.evolution` the subpackage, and a config that cannot be run cannot be made, whichever way it is made."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import types

import pytest

import brachiate
from brachiate.evolution import ALGORITHMS, ConfigError, EvolveConfig, preset
from brachiate.evolution.algorithms import ALGORITHM_CLASSES
from brachiate.evolution.run import evolve as evolve_function


def test_brachiate_evolve_is_the_function_and_evolution_the_subpackage():
    package = importlib.import_module("brachiate.evolution")
    assert brachiate.evolution is package and isinstance(package, types.ModuleType)
    assert brachiate.evolve is evolve_function and not isinstance(brachiate.evolve, types.ModuleType)
    assert brachiate.evolution.preset is preset and brachiate.evolution.EvolveConfig is EvolveConfig
    assert inspect.signature(brachiate.evolve) == inspect.signature(evolve_function)
    config = dataclasses.replace(preset("default"), population=4, generations=2, seed=3)
    called = brachiate.evolve(config)  # the call API users have always made
    direct = evolve_function(config)
    assert called.generations.equals(direct.generations) and called.best == direct.best


@pytest.mark.parametrize("change, words", [
    ({"population": 3}, "population must be >= 4"),
    ({"population": 1}, "population must be >= 4"),
    ({"generations": 0}, "generations must be >= 1"),
    ({"algorithm": "simplex"}, "algorithm must be one of"),
])
def test_a_config_that_cannot_run_is_refused_at_construction(change, words):
    with pytest.raises(ConfigError, match=words):
        dataclasses.replace(preset("default"), **change)
    with pytest.raises(ConfigError, match=words):
        EvolveConfig(**change)


def test_the_unknown_algorithm_error_names_every_registered_one():
    with pytest.raises(ConfigError) as e:
        dataclasses.replace(preset("paper"), algorithm="simplex")
    for name in ALGORITHM_CLASSES:
        assert name in str(e.value)
    assert set(ALGORITHMS) == set(ALGORITHM_CLASSES)  # config's names are the registry's


def test_the_api_error_speaks_of_the_api_not_of_options():
    for change in ({"population": 2}, {"seed": -1}, {"algorithm": "simplex"}):
        with pytest.raises(ConfigError) as e:
            EvolveConfig(**change)
        assert "--" not in str(e.value) and next(iter(change)) in str(e.value)
