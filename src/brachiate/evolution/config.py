"""An evolution run's settings: presets, TOML files, validation with one-line messages.

Every setting lives in a frozen dataclass; a run's ``config.toml`` holds all
of them, resolved, so the folder alone says how it was made. A config file
may name a ``preset`` to start from and override any key; unknown keys,
wrong types and out-of-range values are refused with a message naming the
key (and a guess at the intended key).

Presets (docs/model.md, Evolution, and docs/evolution.md):

- ``paper``: the paper's rules, one-point crossover, no mutation.
- ``default``: the paper's rules with Gaussian mutation.
- ``gibbon``: ``default`` with the 0.92 m gibbon arm.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.util
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..body import PRESETS as BODY_PRESETS
from ..body import Body, BodyError
from ..genome import BoundsError, GenomeBounds
from ..simulation import Settings, SettingsError
from . import registry
from .operators import CROSSOVERS, MUTATIONS

#: The sections every algorithm reads; each of the others is read by the algorithms that declare it
#: (their ``settings``, `evolution.registry`), and a config that sets one for another algorithm is refused
#: (`check_settings_belong`). [selection] energy is read by every algorithm (what "efficiency" is).
SHARED_SECTIONS = ("body", "simulation", "genome", "hypervolume", "budget")


def algorithm_names() -> tuple[str, ...]:
    """Every algorithm's name, in the declared order: the registry's (`evolution.registry`)."""
    return registry.names()


def algorithm_settings() -> dict[str, tuple[str, ...]]:
    """Each section that only some algorithms read (in `SECTIONS`'s order): the algorithms that declare it."""
    classes = registry.classes()
    for name, cls in classes.items():
        wrong = [s for s in cls.settings if s not in SECTIONS or s in SHARED_SECTIONS]
        if wrong:
            raise registry.RegistryError(
                f"algorithm {name!r} declares {', '.join(wrong)}: not a section that only some algorithms read "
                f"(one of {', '.join(s for s in SECTIONS if s not in SHARED_SECTIONS)})")
    return {s: owners for s in SECTIONS if (owners := tuple(n for n, c in classes.items() if s in c.settings))}


def __getattr__(name: str):
    """``ALGORITHMS`` (`algorithm_names`) and ``ALGORITHM_SETTINGS`` (`algorithm_settings`), built from the
    algorithms' declarations each time they are asked for (the registry's, whatever has been declared since)."""
    if name == "ALGORITHMS":
        return algorithm_names()
    if name == "ALGORITHM_SETTINGS":
        return algorithm_settings()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


SHARED_SETTINGS = {("selection", "energy")}
#: Settings read only when another key of their section has one of some values: (section, key) -> (the
#: switch, its values that read it). A config that sets one, at a value other than its preset's, while the
#: switch is otherwise is refused (`check_settings_read`): it would change nothing.
SWITCHED_SETTINGS = {
    ("mutation", "rate"): ("kind", ("gaussian",)),
    ("mutation", "scale"): ("kind", ("gaussian",)),
    ("selection", "reserve_share"): ("stable_rule", ("reserve",)),
    ("selection", "tournament_size"): ("parents", ("tournament",)),
}

#: Sizes beyond any real experiment, refused because they can only exhaust memory or never end
#: (docs/evolution.md, "Settings and presets"); a generation of 10^7 brachiators is 2 GB of genes.
POPULATION_MAX = 10_000_000
GENERATIONS_MAX = 1_000_000
SEED_MAX = 2**63 - 1


class ConfigError(ValueError):
    """A config that cannot be run: the message names the key and the problem."""


#: Readings of the paper's open selection choices (docs/evolution.md, "Readings of the paper").
STABLE_RULES = ("literal", "complete", "reserve", "none")
PARENT_RULES = ("uniform", "tournament")
ENERGIES = ("paper", "total")
#: What selection ranks on: the paper's Pareto fronts, distance alone, or nothing (the controls).
OBJECTIVES = ("paper", "distance", "neutral")


@dataclass(frozen=True)
class Selection:
    """The paper's breeding pool and parents (docs/model.md, Evolution), and the readings of its open choices."""

    fronts: int = field(default=2, metadata={"unit": "1", "doc": "Pareto fronts in the breeding pool"})
    stable_rule: str = field(default="literal", metadata={"unit": "", "doc": " | ".join(STABLE_RULES)})
    reserve_share: float = field(default=0.25, metadata={
        "unit": "1", "doc": "stable_rule reserve: share of the children with a 60-swing parent"})
    parents: str = field(default="uniform", metadata={"unit": "", "doc": " | ".join(PARENT_RULES)})
    tournament_size: int = field(default=2, metadata={"unit": "1", "doc": "parents tournament: entrants"})
    energy: str = field(default="paper", metadata={
        "unit": "", "doc": "the efficiency selected on: paper (energy to the last grab) | total (whole run)"})
    objective: str = field(default="paper", metadata={
        "unit": "", "doc": "what selection ranks on: paper (D and eta) | distance (D alone) | neutral (nothing)"})


@dataclass(frozen=True)
class Crossover:
    kind: str = field(default="one_point", metadata={"unit": "", "doc": " | ".join(CROSSOVERS)})


@dataclass(frozen=True)
class Mutation:
    kind: str = field(default="none", metadata={"unit": "", "doc": " | ".join(MUTATIONS)})
    rate: float = field(default=0.1, metadata={"unit": "1", "doc": "probability that a gene mutates"})
    scale: float = field(default=0.05, metadata={"unit": "1", "doc": "step s.d. as a fraction of the gene's bounds"})


BUDGET_UNITS = ("simulations", "distinct", "steps")


@dataclass(frozen=True)
class Budget:
    """What a run's budget counts (docs/optimisers.md, "A fair budget"). ``simulations`` (the default): the
    generations' evaluations, ``population + (generations - 1) x (population - 2)``, duplicates included, as
    the paper counts them: the run is its generations. ``distinct``: the run ends after the generation in
    which ``simulations`` distinct genomes have been simulated (a genome simulated before in the run is not
    counted again); ``generations`` is then the most it may run. ``steps``: the run ends after the generation
    in which its RK4 steps (of its distinct genomes' simulations, and of whatever else its algorithm
    integrates) reach ``steps``; `PAPER_STEPS` is the paper's budget in steps."""

    unit: str = field(default="simulations", metadata={"unit": "", "doc": " | ".join(BUDGET_UNITS)})
    simulations: int = field(default=0, metadata={
        "unit": "1", "doc": "0: the generations' own count; distinct: the distinct genomes to simulate"})
    steps: int = field(default=0, metadata={"unit": "1", "doc": "unit steps: the RK4 steps to spend (> 0)"})


#: The paper's budget in RK4 steps: the median over seeds 0-9 of the steps of a run of the paper preset
#: (5,196 simulations at dt = 2 ms; docs/optimisers.md, "A fair budget", which gives the spread).
PAPER_STEPS = 6_082_002


def planned_simulations(population: int, generations: int) -> int:
    """The evaluations of a run of `generations` generations: the first population, then population - 2 a
    generation (the two elites, or survivors, are not simulated again)."""
    return population + (generations - 1) * (population - 2)


@dataclass(frozen=True)
class Hypervolume:
    """How the (distance, efficiency) front is measured (docs/evolution.md)."""

    efficiency_cap: float = field(
        default=1.0, metadata={"unit": "m/J", "doc": "efficiencies above this count as this (+inf included)"}
    )


class _EvolveConfig:
    """Everything that decides an evolution run; the same config and seed give the same run.

    Its fields, in the order of config.toml: the top-level keys, the sections every reading shares, the
    algorithms' own sections (`evolution.registry.sections`: nsga2, epscma, and whatever a new algorithm's
    module brings), then hypervolume, budget and confirm_dt (`EvolveConfig`, made from `FIELDS`)."""

    def __post_init__(self) -> None:
        validate(self)  # a config out of range is never made, so the API refuses it as the CLI does

    @property
    def name(self) -> str:
        """The run's default folder name: PRESET-seedN (``paper-seed0``, ``best-seed3``), with the algorithm
        after the preset where it is not the preset's own (``default-nsga2-seed0``)."""
        if self.algorithm == preset(self.preset).algorithm:
            return f"{self.preset}-seed{self.seed}"
        return f"{self.preset}-{self.algorithm}-seed{self.seed}"

    @property
    def distance_ceiling(self) -> float:
        """The longest possible run: every swing spans 2 L (docs/model.md, What the paper reports) [m]."""
        return 2.0 * self.body.arm_length * self.simulation.max_swings

    def to_dict(self) -> dict:
        out: dict = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if (f.name == "confirm_dt" and not v) or (f.name == "budget" and v == Budget()):
                continue  # left out when off, so that config.toml stays as it was before the setting
            if dataclasses.is_dataclass(v):
                d = v.to_dict() if isinstance(v, Settings) else dataclasses.asdict(v)  # [simulation]: Settings.to_dict
                out[f.name] = {k: (list(x) if isinstance(x, tuple) else x) for k, x in d.items()}
            else:
                out[f.name] = v
        return out


def _section(kind: type) -> tuple:
    return (kind, field(default_factory=kind))


#: EvolveConfig's fields, by name: (type, default), in the order of config.toml; the algorithms' own
#: sections, from their declarations, between the shared ones and [hypervolume].
FIELDS = {
    "preset": (str, "paper"),
    "algorithm": (str, "paper"),
    "seed": (int, 0),
    "population": (int, 100),
    "generations": (int, 53),
    "body": _section(Body),
    "simulation": _section(Settings),
    "genome": _section(GenomeBounds),
    "selection": _section(Selection),
    "crossover": _section(Crossover),
    "mutation": _section(Mutation),
    **{name: _section(kind) for name, kind in registry.sections().items()},
    "hypervolume": _section(Hypervolume),
    "budget": _section(Budget),
    #: re-simulate the final population at dt/4 and take best.json from the confirmed (evolve --confirm-dt)
    "confirm_dt": (bool, False),
}
EvolveConfig = dataclasses.make_dataclass("EvolveConfig", [(name, *spec) for name, spec in FIELDS.items()],
                                          bases=(_EvolveConfig,), frozen=True)
EvolveConfig.__module__, EvolveConfig.__doc__ = __name__, _EvolveConfig.__doc__


#: The sections of a config, by name, in the order of config.toml: the fields of EvolveConfig that are one.
SECTIONS = {f.name: f.default_factory for f in fields(EvolveConfig) if f.default_factory is not dataclasses.MISSING}
#: The sections of algorithms' own options (nsga2, epscma): those their modules declare (`registry.sections`).
ALGORITHM_OPTIONS = tuple(registry.sections())
TOP_KEYS = ("preset", "algorithm", "seed", "population", "generations", "confirm_dt")
#: Keys a config.toml written by a run may hold beyond the settings.
INFO_SECTIONS = ("versions",)

PRESET_NAMES = ("paper", "default", "gibbon", "best")
#: The preset ``best``'s algorithm and settings: the strongest measured at the paper's budget of simulations
#: (docs/optimisers.md, "The start from the orbit"; docs/best_preset.md): orbitcma, epscma's settings with
#: "completes its swings" as a constraint and a fifth of the generations on distance alone.
BEST_ALGORITHM = "orbitcma"
BEST = {"epscma": {"constraint": "complete", "distance_share": 0.2}}


def preset(name: str) -> EvolveConfig:
    """The named preset's config."""
    if name == "best":
        return _apply(EvolveConfig(preset="best", algorithm=BEST_ALGORITHM), BEST, "preset best")
    if name == "paper":
        return EvolveConfig(preset="paper")
    if name == "default":
        return EvolveConfig(preset="default", mutation=Mutation(kind="gaussian"))
    if name == "gibbon":
        return EvolveConfig(preset="gibbon", body=BODY_PRESETS["gibbon"], mutation=Mutation(kind="gaussian"))
    raise ConfigError(f"unknown preset {name!r}; one of {', '.join(PRESET_NAMES)}")


def _suggest(key: str, known) -> str:
    close = difflib.get_close_matches(key, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_type(where: str, value, default):
    """`value` converted to the kind of `default`, or ConfigError."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float) or default is None:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok:
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the largest float
                raise ConfigError(f"{where} is too large for a float") from None
            if not math.isfinite(value):
                raise ConfigError(f"{where} must be finite, got {value}")
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, tuple):
        ok = isinstance(value, (list, tuple)) and len(value) == 2
        if ok:
            value = tuple(_check_type(f"{where}[{i}]", v, 0.0) for i, v in enumerate(value))
    else:  # pragma: no cover - every field has one of the kinds above
        ok = True
    if not ok:
        kind = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
                tuple: "a pair [low, high]"}
        want = next((w for t, w in kind.items() if isinstance(default, t)), "a number")
        raise ConfigError(f"{where} must be {want}, got {value!r}")
    return value


def _apply(base: EvolveConfig, doc: dict, source: str) -> EvolveConfig:
    return dataclasses.replace(base, **_changes(base, doc, source))


def _changes(base: EvolveConfig, doc: dict, source: str) -> dict:
    """The fields of `base` that `doc` changes, each checked (ConfigError naming the key)."""
    changes: dict = {}
    for key, value in doc.items():
        if key in INFO_SECTIONS:
            continue
        if key in SECTIONS:
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: [{key}] must be a table")
            section = getattr(base, key)
            names = {f.name: f for f in fields(section)}
            sub = {}
            for k, v in value.items():
                if k not in names:
                    raise ConfigError(f"{source}: unknown key {k!r} in [{key}]{_suggest(k, names)}")
                sub[k] = _check_type(f"{source}: [{key}] {k}", v, names[k].default)
            if key == "body" and "torso_inertia" not in sub and sub.keys() & {"torso_mass", "torso_length"}:
                sub["torso_inertia"] = None  # a uniform rod again, of the new mass and length
            try:
                changes[key] = dataclasses.replace(section, **sub)
            except (BodyError, SettingsError, BoundsError, ConfigError) as e:
                raise ConfigError(f"{source}: [{key}] {e}") from None
        elif key in TOP_KEYS:
            changes[key] = _check_type(f"{source}: {key}", value, getattr(EvolveConfig(), key))
        else:
            raise ConfigError(f"{source}: unknown key {key!r}{_suggest(key, TOP_KEYS + tuple(SECTIONS))}")
    return changes


def validate(config: EvolveConfig) -> EvolveConfig:
    """The config itself, or ConfigError for a value out of its range."""
    if config.algorithm not in (names := algorithm_names()):
        raise ConfigError(f"algorithm must be one of {', '.join(names)}, got {config.algorithm!r}")
    if config.seed < 0:
        raise ConfigError(f"seed must be >= 0, got {config.seed}")
    if config.seed > SEED_MAX:
        raise ConfigError(f"seed must lie within [0, 2^63 - 1], got {config.seed}")
    if config.population < 4:
        raise ConfigError(f"population must be >= 4 (2 elites and at least 2 children), got {config.population}")
    if config.population > POPULATION_MAX:
        raise ConfigError(f"population must lie within [4, {POPULATION_MAX:,}], got {config.population:,}")
    if config.generations < 1:
        raise ConfigError(f"generations must be >= 1, got {config.generations}")
    if config.generations > GENERATIONS_MAX:
        raise ConfigError(f"generations must lie within [1, {GENERATIONS_MAX:,}], got {config.generations:,}")
    sel = config.selection
    if sel.fronts < 1:
        raise ConfigError(f"[selection] fronts must be >= 1, got {sel.fronts}")
    for key, allowed in (("stable_rule", STABLE_RULES), ("parents", PARENT_RULES), ("energy", ENERGIES),
                         ("objective", OBJECTIVES)):
        if getattr(sel, key) not in allowed:
            raise ConfigError(f"[selection] {key} must be one of {', '.join(allowed)}, got {getattr(sel, key)!r}")
    if sel.objective == "neutral" and (sel.parents != "uniform" or sel.stable_rule == "reserve"):
        raise ConfigError("[selection] objective neutral draws every parent uniformly: it needs parents uniform and "
                          f"a stable_rule other than reserve, got {sel.parents!r} and {sel.stable_rule!r}")
    if not 0.0 <= sel.reserve_share <= 1.0:
        raise ConfigError(f"[selection] reserve_share must lie within [0, 1], got {sel.reserve_share:g}")
    if not 1 <= sel.tournament_size <= 100:
        raise ConfigError(f"[selection] tournament_size must lie within [1, 100], got {sel.tournament_size}")
    if config.crossover.kind not in CROSSOVERS:
        raise ConfigError(f"[crossover] kind must be one of {', '.join(CROSSOVERS)}, got {config.crossover.kind!r}")
    m = config.mutation
    if m.kind not in MUTATIONS:
        raise ConfigError(f"[mutation] kind must be one of {', '.join(MUTATIONS)}, got {m.kind!r}")
    if not 0.0 <= m.rate <= 1.0:
        raise ConfigError(f"[mutation] rate must be within [0, 1], got {m.rate}")
    if not 0.0 <= m.scale <= 1.0:
        raise ConfigError(f"[mutation] scale must lie within [0, 1] (of the bound width), got {m.scale:g}")
    for name in ALGORITHM_OPTIONS:  # the algorithms' own sections check their options themselves
        try:
            getattr(config, name).check_options()
        except ValueError as e:
            raise ConfigError(f"[{name}] {e}") from None
    for module, install in registry.classes()[config.algorithm].needs.items():
        if importlib.util.find_spec(module) is None:  # an optional dependency (cma: the study extra; `make run`)
            raise ConfigError(f"algorithm {config.algorithm} needs the {module} package: pip install {install}")
    if config.hypervolume.efficiency_cap <= 0:
        raise ConfigError(f"[hypervolume] efficiency_cap must be > 0, got {config.hypervolume.efficiency_cap}")
    check_budget(config)
    return config


def check_budget(config: EvolveConfig) -> None:
    """ConfigError for a ``[budget]`` that is out of range or contradicts the run's simulation budget."""
    b = config.budget
    if b.unit not in BUDGET_UNITS:
        raise ConfigError(f"[budget] unit must be one of {', '.join(BUDGET_UNITS)}, got {b.unit!r}")
    planned = planned_simulations(config.population, config.generations)
    if b.simulations < 0:
        raise ConfigError(f"[budget] simulations must be >= 0 (0: the generations' own {planned:,}), got "
                          f"{b.simulations:,}")
    if b.unit != "steps" and b.steps != 0:
        raise ConfigError(f"[budget] steps changes nothing: it is read only with [budget] unit steps, and unit is "
                          f"{b.unit!r}")
    if b.unit == "steps" and b.steps <= 0:
        raise ConfigError(f"[budget] steps must be a positive integer with unit steps, got {b.steps:,}")
    if b.unit == "distinct":
        if b.simulations > planned:
            raise ConfigError(f"[budget] simulations {b.simulations:,} contradicts the simulation budget: "
                              f"{config.generations:,} generations of {config.population:,} simulate at most "
                              f"{planned:,}")
        return
    if b.simulations not in (0, planned):
        raise ConfigError(f"[budget] simulations {b.simulations:,} contradicts the simulation budget: "
                          f"{config.generations:,} generations of {config.population:,} are {planned:,} simulations")
    if b.unit == "steps" and b.simulations and b.steps < b.simulations:
        raise ConfigError(f"[budget] steps {b.steps:,} contradicts the simulation budget given with it: each of its "
                          f"{b.simulations:,} simulations takes at least one step")


def read_toml(path: str | Path) -> dict:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None


def resolve(
    *,
    preset_name: str | None = None,
    config_file: str | Path | None = None,
    overrides: dict | None = None,
    assignments: list[str] | None = None,
) -> EvolveConfig:
    """The config of a run: a preset (the file's ``preset``, else ``paper``), then the file, then overrides.

    ``overrides`` holds top-level keys (``seed``, ``generations``, …) given on
    the command line; None values are ignored. ``assignments`` are
    ``KEY=VALUE`` strings (``mutation.rate=0.2``, ``algorithm=nsga2``), applied
    over the file as if written in it; VALUE is read as TOML (``[0.1, 1.5]``,
    ``true``), or else as a string.
    """
    doc = read_toml(config_file) if config_file is not None else {}
    for a in assignments or ():
        _assign(doc, a)
    source = str(config_file) if config_file is not None else "--set"
    config = resolve_doc(doc, source, preset_name=preset_name, overrides=overrides)
    check_settings_belong(doc, config, source)
    return config


def check_settings_read(config: EvolveConfig, source: str | None = None) -> None:
    """ConfigError naming the first setting of `config` that its own settings leave unread (`SWITCHED_SETTINGS`:
    ``[mutation] rate`` with ``[mutation] kind = "none"``) and that differs from its preset's value, so that
    a setting that would change nothing is never taken silently. A value equal to the preset's is left
    alone: a run's own config.toml holds every key."""
    base = preset(config.preset)
    where = f"{source}: " if source else ""
    for (section, key), (switch, reads) in SWITCHED_SETTINGS.items():
        table = getattr(config, section)
        if getattr(table, switch) in reads or getattr(table, key) == getattr(getattr(base, section), key):
            continue
        raise ConfigError(f"{where}[{section}] {key} changes nothing: it is read only with [{section}] {switch} "
                          f"{' or '.join(reads)}, and {switch} is {getattr(table, switch)!r}")


def check_settings_belong(doc: dict, config: EvolveConfig, source: str) -> None:
    """ConfigError naming the first setting of `doc` that `config.algorithm` does not read and that differs
    from its preset's value, and the algorithms that do read it. A value equal to the preset's changes
    nothing, whoever reads it: a run's own config.toml, which holds every section, can be given again.
    Then, the settings that `config`'s own switches leave unread (`check_settings_read`)."""
    base = preset(config.preset)
    for section, allowed in algorithm_settings().items():
        table = doc.get(section)
        if not isinstance(table, dict) or config.algorithm in allowed:
            continue
        for key in table:
            if (section, key) in SHARED_SETTINGS or not hasattr(getattr(base, section), key):
                continue  # a shared setting, or an unknown key (which resolve_doc has refused already)
            if getattr(getattr(config, section), key) != getattr(getattr(base, section), key):
                raise ConfigError(f"{source}: [{section}] {key} does not belong to algorithm "
                                  f"{config.algorithm!r}; [{section}] is for {', '.join(allowed)}")
    check_settings_read(config, source)


def _assign(doc: dict, assignment: str) -> None:
    key, eq, text = assignment.partition("=")
    key = key.strip()
    if not eq or not key:
        raise ConfigError(f"--set {assignment!r}: expected KEY=VALUE, e.g. mutation.rate=0.2")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word: a string (crossover.kind=uniform)
    section, dot, name = key.partition(".")
    if not dot:
        if key in SECTIONS:
            raise ConfigError(f"--set {assignment!r}: [{key}] is a section; write {key}.FIELD=VALUE")
        doc[key] = value
        return
    if section not in SECTIONS:
        raise ConfigError(f"--set {assignment!r}: unknown section {section!r}{_suggest(section, SECTIONS)}")
    table = doc.setdefault(section, {})
    if not isinstance(table, dict):
        raise ConfigError(f"--set {assignment!r}: [{section}] of the config file is not a table")
    table[name] = value


def simulation_changes(assignments: list[str] | None) -> dict:
    """The ``[simulation]`` settings that ``--set simulation.KEY=VALUE`` strings give (`brachiate simulate`), each
    read and checked as a config file's (ConfigError naming the key); a key of any other section is refused."""
    doc: dict = {}
    for a in assignments or ():
        _assign(doc, a)
        if set(doc) - {"simulation"}:
            raise ConfigError(f"--set {a!r}: brachiate simulate takes simulation.KEY=VALUE only")
    names = {f.name: f for f in fields(Settings)}
    out = {}
    for k, v in doc.get("simulation", {}).items():
        if k not in names:
            raise ConfigError(f"--set: unknown key {k!r} in [simulation]{_suggest(k, names)}")
        out[k] = _check_type(f"--set: [simulation] {k}", v, names[k].default)
    return out


def resolve_doc(doc: dict, source: str, *, preset_name: str | None = None, overrides: dict | None = None):
    """As `resolve`, from a parsed TOML document (`source` names it in messages)."""
    name = preset_name
    if name is None:
        name = doc.get("preset", "paper")
        if not isinstance(name, str):
            raise ConfigError(f"{source}: preset must be a string, got {name!r}")
    elif "preset" in doc and doc["preset"] != name:
        doc = {k: v for k, v in doc.items() if k != "preset"}
    config = preset(name)
    changes = _changes(config, {k: v for k, v in doc.items() if k != "preset"}, source) if doc else {}
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    if given:  # made in one step with the file's, so only the end result need be in range
        changes.update(_changes(config, given, "command line"))
    return dataclasses.replace(config, **changes)


def from_dict(doc: dict, source: str) -> EvolveConfig:
    """A config from a fully resolved dict (a run's config.toml)."""
    name = doc.get("preset", "paper")
    if name not in PRESET_NAMES:
        raise ConfigError(f"{source}: unknown preset {name!r}")
    return validate(_apply(preset(name), {k: v for k, v in doc.items() if k != "preset"}, source))
