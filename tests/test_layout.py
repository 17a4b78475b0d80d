"""The flat layouts, each declared once: a lane's fields (brachiate.lanes) and a genome's genes (dynamics, genome).

The kernels read both by offset (``z[Z.TH * stride + j]``, ``genome[Gene.A0 + i]``); everything else reads a
genome through `brachiate.genome.split` and its views, never by a literal offset (checked over the source).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from brachiate import dynamics as dyn
from brachiate import lanes
from brachiate.dynamics import Gene
from brachiate.genome import GENE_NAMES, GROUP_SLICES, GenomeBounds, GenomeParts, random_population, split, torques

from .conftest import ROOT


def test_lane_fields_are_consecutive_unique_and_named_in_order():
    assert [int(f) for f in lanes.Z] == list(range(lanes.Z_SIZE)) == list(range(len(lanes.LANE_FIELDS)))
    assert lanes.Z_NAMES == tuple(f.name.lower() for f in lanes.Z) == tuple(n for n, _, _ in lanes.LANE_FIELDS)
    assert len(set(lanes.Z_NAMES)) == lanes.Z_SIZE
    assert all(unit and doc for _, unit, doc in lanes.LANE_FIELDS), "every field has its unit and meaning"
    assert lanes.WORK_SIZE == lanes.Z_SIZE * lanes.LANES


def test_the_candidate_block_mirrors_the_state_field_by_field():
    """_state(z, j, stride, Z_Y) reads the candidate as _state(z, j, stride, 0) reads the state: same order."""
    n_state = len(dyn.Y_NAMES) + len(dyn.TRIG_NAMES)
    assert lanes.Z_Y == n_state
    for f in list(lanes.Z)[:n_state]:
        assert lanes.Z["Y_" + f.name] == lanes.Z_Y + f


Z = lanes.Z


def test_numba_compiles_an_enum_offset_as_its_integer():
    @njit
    def write(z, j, stride, base):
        z[Z.TH * stride + j] = 1.0
        z[(base + Z.PS) * stride + j] = 2.0

    z = np.zeros(lanes.Z_SIZE * 3)
    write(z, 1, 3, lanes.Z_Y)
    assert z[int(Z.TH) * 3 + 1] == 1.0 and z[int(Z.Y_PS) * 3 + 1] == 2.0 and np.count_nonzero(z) == 2


def test_gene_offsets_are_consecutive_and_match_the_names():
    assert [int(g) for g in Gene] == list(range(dyn.GENOME_SIZE))
    assert GENE_NAMES == dyn.GENE_NAMES == tuple(g.name.lower() for g in Gene if g < Gene.A0) + tuple(
        g.name for g in Gene if g >= Gene.A0)
    assert len(set(GENE_NAMES)) == dyn.GENOME_SIZE
    assert tuple(GROUP_SLICES) == GenomeParts._fields == tuple(name for name, _ in dyn.GENE_GROUPS)
    for name, genes in dyn.GENE_GROUPS:
        assert GENE_NAMES[GROUP_SLICES[name]] == genes, name
    assert Gene.B0 - Gene.A0 == dyn.N_KNOTS and GROUP_SLICES["knots_b"].stop == dyn.GENOME_SIZE


@pytest.mark.parametrize("shape", [(), (7,)])
def test_split_round_trips_and_gives_views(shape):
    pop = random_population(np.random.default_rng(3), 7, GenomeBounds())
    g = pop if shape else pop[2]
    parts = split(g)
    assert np.array_equal(np.concatenate(parts, axis=-1), g)
    assert [p.shape[-1] for p in parts] == [len(genes) for _, genes in dyn.GENE_GROUPS]
    assert all(np.shares_memory(p, g) for p in parts)
    assert np.array_equal(torques(g), np.concatenate([parts.knots_a, parts.knots_b], axis=-1))
    named = dict(zip(GENE_NAMES, np.moveaxis(g, -1, 0), strict=True))
    assert np.array_equal(parts.start[..., 1], named["theta0"]) and np.array_equal(parts.knots_b[..., 0], named["B0"])
    assert split(list(pop[2])).knots_a.tolist() == pop[2, Gene.A0:Gene.B0].tolist()


@pytest.mark.parametrize("bad", [np.zeros(24), np.zeros((3, 26)), np.float64(1.0)])
def test_split_refuses_what_is_not_a_genome(bad):
    with pytest.raises(ValueError, match="a genome has 25 genes"):
        split(bad)


# --- no literal offsets into a genome -----------------------------------------------------------------------
_CONVERSIONS = {"as_genome", "asarray", "array", "ascontiguousarray"}
#: (file, expression) left as they are for now, each with its reason.
_KNOWN: set[tuple[str, str]] = set()  # (file, expression) pairs allowed to slice by hand: none


def _is_genome(node: ast.AST, names: set[str]) -> bool:
    """A name that holds a genome, or x["genome"]."""
    if isinstance(node, ast.Name):
        return node.id in names
    return isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant) and node.slice.value == "genome"


def _genome_names(tree: ast.AST) -> set[str]:
    """`genome`, and the names assigned a conversion of one (g = as_genome(genome), np.asarray(genome, float))."""
    names = {"genome"}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) and node.value.args
                and ast.unparse(node.value.func).split(".")[-1] in _CONVERSIONS
                and _is_genome(node.value.args[0], names)):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def _literal(node: ast.AST) -> bool:
    """An int literal, or arithmetic that starts with one (3, -1, 3 + N_KNOTS, 3 + i + 1)."""
    while isinstance(node, ast.BinOp):
        node = node.left
    if isinstance(node, ast.UnaryOp):
        node = node.operand
    return isinstance(node, ast.Constant) and type(node.value) is int


def literal_genome_offsets(source: str) -> list[tuple[int, str]]:
    """(line, expression) of every genome indexed or sliced with a literal offset on its gene axis (an index's
    last element): genome[3:], g[:3], b["genome"][3 + N_KNOTS:], genomes are not looked at."""
    tree = ast.parse(source)
    names = _genome_names(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and _is_genome(node.value, names):
            gene = node.slice.elts[-1] if isinstance(node.slice, ast.Tuple) and node.slice.elts else node.slice
            bounds = [b for b in (gene.lower, gene.upper) if b is not None] if isinstance(gene, ast.Slice) else [gene]
            if any(_literal(b) for b in bounds):
                found.append((node.lineno, ast.unparse(node)))
    return found


def test_the_check_finds_literal_offsets_and_passes_named_ones():
    bad = ("a = genome[3:14]\nb = genome[:, 3:]\ng = as_genome(genome)\nc = g[0]\nd = r['genome'][3 + N_KNOTS:]\n"
           "e = genome[3 + i]\n")
    assert [line for line, _ in literal_genome_offsets(bad)] == [1, 2, 4, 5, 6]
    good = ("a = genome[Gene.A0 + i + 1]\nb = genome[i]\nc = split(genome).start\nd = genome.shape[0]\n"
            "t = table(genome)\ne = t[0]\nf = genomes[i]\n")
    assert literal_genome_offsets(good) == []


def test_no_genome_is_sliced_with_a_literal_offset():
    """The layout is split() and Gene: a literal offset (genome[3:], g[:3]) would break silently if it changed."""
    found, looked_at = [], 0
    for folder in ("src", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            looked_at += 1
            rel = path.relative_to(ROOT).as_posix()
            found += [f"{rel}:{line}: {text}" for line, text in literal_genome_offsets(path.read_text())
                      if (rel, text) not in _KNOWN]
    assert looked_at > 20
    assert not found, "use brachiate.genome.split / torques (or dynamics.Gene in a kernel):\n" + "\n".join(found)




# --- the kernels' flat vectors (dynamics) -------------------------------------------------------------------
@pytest.mark.parametrize("layout, fields, names", [
    (dyn.K, dyn.MODEL_CONSTANTS, dyn.K_NAMES), (dyn.S, dyn.SETTINGS_VECTOR, dyn.S_NAMES),
    (dyn.R, dyn.RESULT_ROW, dyn.R_NAMES), (dyn.Stop, dyn.STOPS, dyn.STOP_NAMES),
])
def test_each_flat_vector_is_numbered_from_its_declaration(layout, fields, names):
    """The offsets, the names and the module constants (K_L, R_STEPS, …) all come from one declaration."""
    assert [int(f) for f in layout] == list(range(len(fields)))
    assert names == tuple(f.name.lower() for f in layout) == tuple(name for name, _, _ in fields)
    assert all(doc for _, _, doc in fields), "every field has its meaning"
    prefix = "STOP" if layout is dyn.Stop else layout.__name__
    for f in layout:
        assert type(getattr(dyn, f"{prefix}_{f.name}")) is int and getattr(dyn, f"{prefix}_{f.name}") == f


def test_the_crossings_and_the_grab_and_trajectory_columns_are_numbered_from_their_lists():
    """The crossings a step locates (dynamics.Crossing: the events, then the kinks) and the columns of a grab
    record (G) and a trajectory sample (T) are IntEnums of one list of names each; no kernel numbers them by
    hand (a constant EV_GRAB = 0, a column grabs[i, 2])."""
    import re

    assert [c.name.lower() for c in dyn.Crossing] == [name for name, _, _ in dyn.CROSSINGS]
    assert [int(c) for c in dyn.Crossing] == list(range(len(dyn.CROSSINGS)))
    assert [c.name for c in dyn.Crossing][: dyn.N_EVENTS] == ["GRAB", "INVERTED", "CEILING"]
    assert all(c.name.startswith("KINK") for c in dyn.Crossing if c >= dyn.N_EVENTS)
    for layout, names in ((dyn.G, dyn.G_NAMES), (dyn.T, dyn.T_NAMES)):
        assert tuple(f.name.lower() for f in layout) == names and [int(f) for f in layout] == list(range(len(names)))
    src = Path(dyn.__file__).parent
    for name in ("dynamics.py", "lanes.py", "gpu.py", "simulation.py"):
        text = (src / name).read_text(encoding="utf-8")
        assert not re.findall(r"^(?:EV|KINK)_[A-Z_]+ = \d", text, re.M), name
        assert not re.findall(r"\b(?:grabs|traj|rows)\[[^\]\n]*,\s*\d+\]", text), name
        assert not re.findall(r"\bwhich [!=]= \d", text), name


def test_numba_compiles_a_dynamics_offset_as_its_integer():
    @njit
    def read(k, r):
        r[dyn.R.STEPS] = k[dyn.K.L]
        r[dyn.R.STOP] = np.int64(dyn.Stop.CEILING)
        return r

    r = read(np.arange(dyn.K_SIZE, dtype=float), np.zeros(dyn.R_SIZE))
    assert (r[int(dyn.R.STEPS)], r[int(dyn.R.STOP)]) == (int(dyn.K.L), int(dyn.Stop.CEILING))
    assert np.count_nonzero(r) == 2


# --- the measures, declared once (simulation.MEASURES) ------------------------------------------------------
def test_every_place_that_names_the_measures_agrees_with_their_declaration():
    """evaluate's keys, Result's fields, simulate --json's keys, the individuals' attributes and columns are all
    the declared measures, in order; each is read from a field of the kernels' row or computed (_derived)."""
    import dataclasses

    from brachiate import evaluate, simulate
    from brachiate.evolution import problem, tables
    from brachiate.simulation import MEASURES, RESULT_MEASURES, Result

    names = [m.name for m in MEASURES]
    assert len(set(names)) == len(names) and all(m.doc and m.dtype in tables.COLUMN_TYPES for m in MEASURES)
    assert all(m.row in dyn.R_NAMES for m in MEASURES if m.row is not None)
    genome = [0.5] + [0.0] * 24
    got = evaluate(np.array([genome]))
    assert list(got) == names
    result = simulate(genome)
    assert set(RESULT_MEASURES) <= {f.name for f in dataclasses.fields(Result)}
    assert set(names) - set(RESULT_MEASURES) == {"stop_code"}  # named by stop_reason
    assert all(getattr(result, n) == got[n][0] or n == "periodicity" for n in RESULT_MEASURES)
    assert list(result.measures()) == [m.name for m in MEASURES if m.contract] + ["grabs"]
    stored = [m.name for m in MEASURES if m.stored]
    assert list(problem.MEASURES) == stored
    schema = tables.INDIVIDUAL_SCHEMA
    assert [n for n in schema.names if n in names] == stored + list(problem.COSTS)  # costs: after the columns
    assert all(schema.field(m.name).type == tables.COLUMN_TYPES[m.dtype] for m in MEASURES if m.stored)


def test_a_measure_declared_once_reaches_evaluate_and_the_run_tables():
    """A new measure is one entry of MEASURES: evaluate gives it and a stored one gets its column."""
    import dataclasses

    from brachiate import get_body
    from brachiate.evolution import tables
    from brachiate.simulation import MEASURES, Measure, _measures

    steps = Measure("steps_again", "", "RK4 steps, a second time", "int64", row="steps")
    row = np.zeros((2, dyn.R_SIZE))
    row[:, dyn.R.STEPS] = (7, 9)
    got = _measures(row, get_body("paper"), (*MEASURES, steps))
    assert got["steps_again"].tolist() == [7, 9] and got["steps_again"].dtype == np.int64
    assert tables.measure_fields((*MEASURES, steps))[-1] == ("steps_again", tables.COLUMN_TYPES["int64"])
    unstored = dataclasses.replace(steps, stored=False)
    assert tables.measure_fields((*MEASURES, unstored)) == tables.measure_fields()
