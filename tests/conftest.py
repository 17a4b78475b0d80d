"""Fixtures: the reference cases in tests/data and the installed CLI. Hooks: the quick tier, and the order and
the numba cache of a run on several workers (pytest-xdist).

The quick tier (`make check`, `pytest -m quick`) is the tests named in QUICK: for every module of the package,
tests of it that take seconds. Collection fails if a module has none or an entry names no test, so the tier keeps
covering every module as modules and tests come and go.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from . import forked_cli

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
# The reference cases, kept in the repository (tests/data/README.md says where they come from).
VECTORS_PATH = DATA / "simulate_cases.json"
PACKAGE = ROOT / "src" / "brachiate"


def load_vectors() -> dict:
    return json.loads(VECTORS_PATH.read_text())


@pytest.fixture(scope="session")
def vectors() -> dict:
    return load_vectors()


def installed_cli() -> str:
    """The installed `brachiate` command, beside the running interpreter."""
    exe = Path(sys.executable).with_name("brachiate")
    if exe.is_file():
        return str(exe)
    found = shutil.which("brachiate")
    if not found:
        raise FileNotFoundError("the brachiate command is not installed (run `make install`)")
    return found


@pytest.fixture(scope="session")
def cli() -> str:
    """The installed `brachiate` command: ``subprocess.run([cli, ...])`` runs it in a child forked from the test
    process (tests/forked_cli.py says when, and when it runs as written instead)."""
    return installed_cli()


def number(v) -> float:
    """A number of the JSON contract: non-finite ones come as strings."""
    return float(v)


# --- the quick tier -------------------------------------------------------------------------------------------
#: Each module of src/brachiate ("" is the package itself) and the tests of the quick tier that exercise it: node ids
#: or their beginnings (a file, a test with all its parameters).
QUICK = {
    "": ["tests/test_api.py::test_the_api_error_speaks_of_the_api_not_of_options"],
    "__main__": ["tests/test_cli.py::test_cli_habits"],
    "body": ["tests/test_body.py"],
    "runs": ["tests/test_crash.py::test_reading_a_table_starts_no_thread",
             "tests/test_evolve.py::test_a_running_run_keeps_one_file_a_generation_and_writes_individuals_once"],
    "dynamics": ["tests/test_physics.py::test_mechanical_energy_is_conserved_without_torque",
                 "tests/test_physics.py::test_grab_keeps_torso_momentum_about_shoulder_and_never_adds_kinetic_energy"],
    "jitcache": ["tests/test_jitcache.py::test_jitcache_knows_numba_not_the_simulator",
                 "tests/test_jitcache.py::test_a_numba_whose_internals_were_not_checked_is_refused_loudly"],
    "genome": ["tests/test_genome.py"],
    "lanes": ["tests/test_lanes.py::test_lanes_equal_one_brachiator_at_a_time_bit_for_bit",
              "tests/test_lanes.py::test_every_flat_array_offset_has_its_name_in_order"],
    "gpu": ["tests/test_cuda_glue.py::test_cuda_without_a_gpu_is_a_clear_error",
            "tests/test_cuda_glue.py::test_unknown_device_is_refused"],
    "simulation": ["tests/test_evaluate.py", "tests/test_stops.py"],
    "validation": ["tests/test_export.py::test_writing_needs_no_mujoco"],
    "validation.export": ["tests/test_export.py::test_the_file_holds_the_gait_as_data",
                          "tests/test_export.py::test_the_api_refuses_a_bad_genome"],
    "validation.mujoco_model": ["tests/test_mujoco.py::test_mujoco_model_has_the_bodys_mass_and_inertia"],
    "evolution": ["tests/test_api.py::test_brachiate_evolve_is_the_function_and_evolution_the_subpackage"],
    "evolution.config": ["tests/test_cli_evolve.py::test_presets",
                      "tests/test_cli_evolve.py::test_config_file_overrides_the_preset_and_the_command_line_overrides"],
    "evolution.selection": ["tests/test_selection.py"],
    "evolution.operators": ["tests/test_genome.py::test_a_child_takes_every_gene_from_between_its_parents"],
    "evolution.problem": ["tests/test_problem_memo.py::test_repeated_genomes_are_simulated_once_and_measured_alike"],
    "evolution.algorithms": ["tests/test_algorithms.py::test_the_registry_and_the_config_name_the_same_algorithms",
                          "tests/test_algorithms.py::test_epscma_fitness_ranks_the_infeasible_below_every_feasible",
                          "tests/test_algorithms.py::test_a_setting_of_another_algorithm_is_refused_by_name"],
    "evolution.confirm": ["tests/test_fronts.py::test_confirm_rejects_a_step_artefact"],
    "evolution.pymoo_adapter": ["tests/test_architecture.py::test_an_unsupported_pymoo_is_refused_loudly",
                             "tests/test_evolve.py::test_resume_after_a_crash_gives_the_same_files[nsga2]"],
    "evolution.tables": ["tests/test_evolve.py::test_the_run_folder_holds_every_table"],
    "evolution.checkpoint": ["tests/test_evolve.py::test_resume_after_a_crash_gives_the_same_files[paper]"],
    "evolution.run": ["tests/test_evolve.py::test_hypervolume_of_a_known_front"],
    "cluster": ["tests/test_bad_input.py::test_a_bad_scheduler_address_waits_only_for_the_connect_timeout"],
    "sweep": ["tests/test_cluster.py::test_sweep_file_grid_and_errors"],
    "analysis": ["tests/test_report.py::test_fig5_points_are_the_generation_means"],
    "analysis.data": ["tests/test_report.py::test_fig3_fronts_are_the_ranks_of_the_first_generation"],
    "analysis.stats": ["tests/test_report.py::test_bootstrap_intervals_match_the_slow_way"],
    "periodicity": ["tests/test_study.py::test_the_paper_variant_of_periodicity_is_the_measure"],
    "return_map": ["tests/test_periodic.py::test_newton_finds_a_known_fixed_point_and_its_multipliers"],
    "analysis.claims": ["tests/test_report.py::test_claims_verdicts_are_computed_from_the_data"],
    "analysis.study": ["tests/test_study.py::test_wilson_interval_is_the_score_interval"],
    "analysis.indicators": ["tests/test_indicators.py"],
    "analysis.fronts": ["tests/test_fronts.py::test_nondominated_with_infinite_efficiency",
                        "tests/test_fronts.py::test_write_and_load_round_trip"],
    "analysis.figures": ["tests/test_figures.py::test_the_overlap_check_finds_a_box_or_legend_over_data"],
    "analysis.geometry": ["tests/test_report.py::test_animation_frames_follow_the_trajectory_in_time"],
    "analysis.animation": ["tests/test_figures.py::test_animation_options_are_checked"],
    "analysis.report": ["tests/test_figures.py::test_an_omitted_figure_is_one_line_in_the_report"],
    "analysis.sweep_report": ["tests/test_sweep_report.py::test_the_hypervolume_figure_keeps_its_legend_off_the_data"],
    "environment": ["tests/test_cluster.py::test_a_bad_numba_thread_count_in_the_"
                    + "environment_is_one_line[0]", "tests/test_environment.py"],
    "limits": ["tests/test_bad_input.py::test_the_limits_leave_the_defaults_and_the_presets_alone"],
    "children": ["tests/test_children.py"],
    "docsection": ["tests/test_docsection.py"],
    "genome_file": ["tests/test_inputs_adversarial.py::test_the_api_reads_a_genome_file_as_the_command_does",
                    "tests/test_inputs_adversarial.py::test_a_key_given_twice_is_refused_by_name"],
    "evolution.registry": ["tests/test_registry.py::test_the_registry_is_the_config_s_list_in_its_order",
                        "tests/test_registry.py::test_a_wrong_declaration_is_refused"],
    "evolution.hv": ["tests/test_hypervolume.py"],
    "evolution.algorithms.base": [
        "tests/test_algorithms.py::test_survivors_fill_by_rank_and_thin_the_split_front_along_distance"],
    "evolution.algorithms.pymoo_base": ["tests/test_evolve.py::test_resuming_a_finished_run_changes_nothing[nsga2]"],
    "analysis.archive": ["tests/test_fronts.py::test_a_part_from_an_optimiser_run_is_that_runs_confirmed_front"],
    "analysis.placement": [
        "tests/test_figures.py::test_placement_keeps_what_it_places_off_the_figure_and_forgets_a_dropped_figure"],
    "cli": ["tests/test_cli.py::test_json_output_is_the_contract",
            "tests/test_bad_input.py::test_usage_errors_are_one_line[no argument]",
            "tests/test_bad_input.py::test_messages_with_newlines_are_folded"],
    "analysis.linked": ["tests/test_explore.py::test_the_notebook_shows_the_same_fragment"],
    "analysis.charts": ["tests/test_report_figures.py::test_the_pages_charts_plot_the_runs_tables"],
    "analysis.explore": ["tests/test_explore.py::test_a_run_view_follows_a_run_and_knows_a_changed_one"],
    "orbit_periodicity": ["tests/test_periodicity_gait.py::"
                          + "test_projecting_a_front_gaits_start_onto_its_fixed_point_leaves_its_efficiency"],
    "evolution.illumination": ["tests/test_frontier.py::test_map_elites_is_deterministic_given_its_seed"],
    "analysis.calibration": ["tests/test_study_calibration.py::test_fig6_wilcoxon_holds_its_level_under_permutation"],
    "evolution.algorithms.orbitcma": [
        "tests/test_orbit.py::test_orbitcma_end_to_end_its_genomes_start_on_their_orbits_and_its_steps_count_the_projection"],
}
#: The checks of the repository itself, in the tier too.
QUICK_ALSO = ["tests/test_architecture.py", "tests/test_dependencies.py", "tests/test_standalone.py"]


def package_modules() -> set[str]:
    """The modules of src/brachiate by dotted name under it ("" for the package itself)."""
    names = set()
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(PACKAGE).with_suffix("").parts)
        names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def algorithm_tests() -> dict[str, list[str]]:
    """The quick test of each module that declares an algorithm, where QUICK names none: its run resumed
    (tests/test_evolve.py, every algorithm of the registry), so that a new algorithm is one new module."""
    from brachiate.evolution import registry

    test = "tests/test_evolve.py::test_resuming_a_finished_run_changes_nothing"
    return {cls.__module__.removeprefix("brachiate."): [f"{test}[{name}]"] for name, cls in registry.classes().items()}


def _quick(config, items) -> None:
    """Mark the tests QUICK names (and `algorithm_tests`); fail if a module has no entry, or, when the whole suite
    is collected, if an entry names no test."""
    quick = {**algorithm_tests(), **QUICK}
    prefixes = [p for tests in quick.values() for p in tests] + QUICK_ALSO
    matched = set()
    for item in items:
        hit = {p for p in prefixes if item.nodeid.startswith(p)}
        if hit:
            item.add_marker(pytest.mark.quick)
            matched |= hit
    problems = [f"{'brachiate.' + m if m else 'the package brachiate'} has no test in conftest.QUICK"
                for m in sorted(package_modules() - quick.keys())]
    problems += [f"conftest.QUICK names brachiate.{m}, which is no module"
                 for m in sorted(quick.keys() - package_modules())]
    here = config.invocation_params.dir
    if any((here / a.partition("::")[0]).resolve() in (ROOT, ROOT / "tests") for a in config.args):
        problems += [f"conftest.QUICK names {p}, which is no test" for p in prefixes if p not in matched]
    if problems:
        raise pytest.UsageError("the quick tier does not cover the package:\n  " + "\n  ".join(problems))


# --- several workers (pytest-xdist) ---------------------------------------------------------------------------
#: Tests that take longest (tens of seconds each): on several workers they start first, so that the short ones
#: fill in around them instead of one long test running alone at the end.
LONG = [
    "tests/test_first_time.py",  # one group (below): every README command in a fresh clone, cold caches
    "tests/test_crash.py::test_sigkill_at_random_moments",
    "tests/test_crash.py::test_a_crash_before_any_file_operation_resumes_to_the_same_bytes",
    "tests/test_crash.py::test_sigkill_in_the_middle_of_each_new_algorithms_run",
    "tests/test_jitcache.py::test_an_edit_of_the_physics_reaches_the_cached_lanes",
    "tests/test_jitcache.py::test_a_cold_start_compiles_the_slow_path_in_a_helper_and_gives_the_same_results",
    "tests/test_cluster.py::test_sweep_on_a_cluster_equals_local_runs_and_survives_a_killed_worker",
    "tests/test_extend.py::test_a_crash_at_every_operation_of_an_extension",
    "tests/test_crash.py::test_a_crash_anywhere_in_a_sweep_resumes_to_the_same_bytes",
    "tests/test_jitcache.py::test_the_helper_can_be_switched_off",
    "tests/test_cluster.py::test_interrupted_sweep_completes_when_run_again",
    "tests/test_crash.py::test_sigint_and_sigterm_stop_the_run_resumably",
    "tests/test_report_parallel.py::test_gaits_found_in_a_forked_process_give_the_same_bytes_as_serial",
    "tests/test_crash.py::test_damaged_folders_are_one_line_errors",
]
#: Test files whose module-scoped fixtures are runs or reports that take long to make: each goes whole to one worker
#: (`--dist loadgroup`), which makes them once.
GROUPED = ["tests/test_figures.py", "tests/test_report.py", "tests/test_sweep_report.py", "tests/test_study.py",
           "tests/test_optimisers_benchmark.py", "tests/test_front_gaits.py", "tests/test_fronts.py",
           "tests/test_periodic.py", "tests/test_reference_cases.py", "tests/test_first_time.py",
           "tests/test_report_adversarial.py"]


def _rank(item) -> int:
    for i, p in enumerate(LONG):
        if item.nodeid.startswith(p):
            return i
    return len(LONG)


def pytest_collection_modifyitems(config, items):
    _quick(config, items)
    # On several workers: each worker collects, and the controller schedules what they collected, so the order and
    # the groups are made on the workers (where config.option.numprocesses is not set; workerinput is).
    if getattr(config.option, "numprocesses", None) or hasattr(config, "workerinput"):
        items.sort(key=_rank)  # stable: the others keep their order
        for item in items:
            path = item.nodeid.partition("::")[0]
            if path in GROUPED:
                item.add_marker(pytest.mark.xdist_group(path))


# The numba kernels compiled once, before the workers start: each worker would otherwise find the cache cold and
# compile them too, all at once. Run on the controller (a process of its own, so that the controller imports
# nothing of the package); without xdist the test process compiles them itself, on first use.
WARM_UP = """
import numpy as np
import brachiate
g = [0.5] + [0.0] * 24
brachiate.simulate(g)
brachiate.evaluate(np.array([g, g]))
"""


def pytest_configure(config):
    config.addinivalue_line("markers", "real_cli: run this test's brachiate commands as written, not forked "
                            "(tests/forked_cli.py)")
    with contextlib.suppress(FileNotFoundError):
        forked_cli.install(installed_cli())  # unless BRACHIATE_TEST_REAL_CLI=1
    if getattr(config, "workerinput", None) is None and getattr(config.option, "numprocesses", None):
        try:
            r = subprocess.run([sys.executable, "-c", WARM_UP], capture_output=True, text=True, timeout=900)
        except subprocess.TimeoutExpired:
            r = None
        if r is None or r.returncode != 0:
            config.issue_config_time_warning(pytest.PytestWarning(
                "numba's cache could not be warmed before the workers started (each worker compiles): "
                + ("timed out" if r is None else r.stderr.strip()[-500:])), stacklevel=2)


@pytest.fixture
def procs():
    """Processes a test starts (Dask schedulers and workers: tests/test_cluster.py `Processes`), each in its
    own session, all killed at the end; shared by the cluster tests and the cold-sweep tests."""
    from .test_cluster import Processes

    ps = Processes()
    try:
        yield ps
    finally:
        ps.stop()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    """A test marked real_cli runs its commands as written."""
    real = item.get_closest_marker("real_cli") is not None
    if real:
        forked_cli.enabled(False)
    try:
        yield
    finally:
        if real:
            forked_cli.enabled(True)
