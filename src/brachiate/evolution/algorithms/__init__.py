"""The algorithms, one module each, all on the same `BrachiationProblem`: each starts from the same first
population for a given seed (the paper's smooth random walks, docs/model.md, Evolution) and spends the same
budget: the first population, then ``population - 2`` evaluations a generation.

- `base`: the `Algorithm` interface, `Population`, each generation's generator, the shared selection;
- `paper` (Timm & Lipson's), `random_search` (``random``: the paper's elites and fresh draws);
- `pymoo_base` and the pymoo algorithms `nsga2`, `smsemoa`, `agemoea2`, `moead`;
- `epscma`: ε-constraint CMA-ES restarts and their objective, `eps_constraint_fitness`.

Each algorithm's class declares its name, its place in the lists and the settings sections it reads, and
`evolution.registry` finds it here: a new algorithm is a new module of this package (docs/architecture.md).
This package's names below are the ones the rest of brachiate (and users) import.
"""

from __future__ import annotations

from .. import registry
from .agemoea2 import AGEMOEA2Algorithm
from .base import N_ELITES, Algorithm, Population, generation_rng, make_algorithm, rng_state, survivors
from .epscma import EpsCMAAlgorithm, eps_constraint_fitness
from .moead import MOEADAlgorithm
from .nsga2 import NSGA2Algorithm
from .paper import PaperAlgorithm
from .pymoo_base import PymooAlgorithm
from .random_search import RandomSearch
from .smsemoa import SMSEMOAAlgorithm

#: Every algorithm by its config name, in the declared order (the registry's; config.ALGORITHMS).
ALGORITHM_CLASSES = registry.classes()
#: The algorithms that see the normalised objectives (distance / ceiling, η / (η + 1 m/J)).
NORMALISED = tuple(name for name, cls in ALGORITHM_CLASSES.items() if cls.normalised)

__all__ = [
    "AGEMOEA2Algorithm", "ALGORITHM_CLASSES", "Algorithm", "EpsCMAAlgorithm", "MOEADAlgorithm", "N_ELITES",
    "NORMALISED", "NSGA2Algorithm", "PaperAlgorithm", "Population", "PymooAlgorithm", "RandomSearch",
    "SMSEMOAAlgorithm", "eps_constraint_fitness", "generation_rng", "make_algorithm", "rng_state", "survivors",
]
