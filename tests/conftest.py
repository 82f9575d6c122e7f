"""Shared fixtures: synthetic scenes with known answers; and the markers
of the tests that need Drake.

Markers (registered in pyproject.toml): ``sim`` is given here to every test
of a module that imports pydrake or fgm_drake.systems at its top level,
itself or through a helper module of tests/ (drake_images.py), and to a
test whose function, or a fixture of its module it uses, imports one; a
test that needs Drake otherwise (a subprocess that loads it, an example)
carries ``@pytest.mark.sim`` itself. ``slow`` (over about a second) is given
here to the test functions listed in ``SLOW`` (every parameter of each),
measured in one ``--durations=0`` run of the whole suite, and written on a
few tests in place (``@pytest.mark.slow``); ``browser`` (headless Chromium)
and ``peers`` (.venv-peers) are written on the tests. ``make test-fast`` runs
``-m "not slow and not browser and not peers"``; ``-m "not sim"`` runs the
numpy core alone, ``-m sim`` the Drake layer.

To recalibrate: ``pytest --durations=0``, then list in ``SLOW`` each test
function one of whose tests (setup + call + teardown) took more than about
a second.
A name here that no longer names a test is warned of on a run of the whole
suite.
"""

import ast
import warnings
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from fgm_drake.synthetic import render


@pytest.fixture(scope="session")
def scene_cache():
    cache = {}

    def get(shape, **kwargs):
        key = (shape, tuple(sorted(kwargs.items())))
        if key not in cache:
            cache[key] = render(shape, **kwargs)
        return cache[key]

    return get


def filled_ellipse_mask(shape, center, a, b, angle_rad):
    """A bool mask of a filled ellipse: semi-axes a (along angle) and b [px]."""
    v, u = np.mgrid[: shape[0], : shape[1]].astype(float)
    du, dv = u - center[0], v - center[1]
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = c * du + s * dv, -s * du + c * dv
    return (x / a) ** 2 + (y / b) ** 2 <= 1.0


# The test functions marked slow here (each with all its parameters), by
# module: the seconds its slowest test took in the calibrating run, on 2
# cores shared with other work (2-3x what an idle machine takes). Each took
# more than a second; a module-scoped fixture's cost shows on the first test
# that uses it. Kept fast although it took 1.3 s: test_packaging.py's
# test_core_never_imports_pydrake, the core's one check of that in test-fast
# (test_imports.py checks each module alone, 27 interpreters, slow).
SLOW = {
    "test_allocator.py": {
        "test_an_unknown_choice_is_a_clear_error_and_nothing_runs": 1.4,
    },
    "test_background.py": {
        "test_the_kept_background_is_the_render_with_each_trials_noise": 2.4,
    },
    "test_batches.py": {
        "test_a_batch_with_a_trial_in_error_exits_1_after_writing_everything": 1.9,
        "test_a_worker_caps_its_library_threads_at_its_share_unless_the_user_set_them": 2.5,
        "test_an_interrupted_dask_batch_cancels_its_tasks": 16.2,
        # It failed in that run, after waiting 240 s for a first record.
        "test_ctrl_c_saves_the_finished_trials_stops_the_workers_and_says_how_to_resume": 240.2,
        "test_workers_that_die_as_they_start_stop_the_batch_and_record_nothing": 11.8,
    },
    "test_cli.py": {
        "test_console_script_runs": 3.7,
        "test_plan_output_into_a_closed_pipe_ends_quietly": 3.9,
    },
    "test_clutter.py": {
        "test_a_clutter_batch_reports_the_clearing_table": 25.3,
        "test_a_region_too_small_for_the_objects_is_a_clear_error": 2.1,
        "test_a_two_object_scene_is_cleared_into_the_bin": 27.5,
        "test_objects_are_placed_apart_by_their_collision_geometry": 1.1,
    },
    "test_pile.py": {
        "test_an_object_that_falls_off_the_table_while_dropping_is_dropped_again": 3.5,
        "test_an_object_that_keeps_falling_off_gives_the_pile_up": 2.5,
        "test_waiting_objects_rest_apart_on_the_floor_out_of_the_cameras_view": 1.4,
    },
    "test_control.py": {
        "test_a_simulation_context_renders_segments_and_plans_as_a_full_one": 1.4,
        "test_drake_and_python_commands_agree_along_a_trajectory": 1.2,
        "test_trials_give_the_same_records_with_labels_and_render_engines_kept": 8.9,
    },
    "test_grasp_planners.py": {
        "test_antipodal_grasps_across_the_object_clear_of_the_table": 1.1,
    },
    "test_imports.py": {
        "test_each_core_module_imports_alone_without_pydrake": 1.9,
    },
    "test_judge.py": {
        "test_the_plans_opening_is_the_chosen_verdicts": 2.5,
        "test_verdicts_are_the_plans_candidates_and_leave_the_scene_as_it_was": 2.6,
    },
    "test_kernels.py": {
        "test_closing_widths_equal_numpy_to_rounding": 1.1,
        "test_compiled_e_steps_agree_for_two_components": 9.9,
        "test_compiled_em_matches_one_iteration_closely": 3.4,
        "test_compiled_plane_fit_equals_numpy_to_rounding": 5.1,
        "test_environment_picks_the_path": 2.0,
        "test_environment_rejects_another_path": 1.3,
        "test_kmeans_plus_plus_start_equals_numpy": 3.5,
        "test_measure_equals_numpy": 2.5,
        "test_median_heights_equal_numpy": 2.1,
        "test_openings_beside_a_neighbour_equal_numpy": 5.1,
        "test_rgbd_foreground_equals_numpy_to_the_last_bit": 1.3,
        "test_scenes_equal_on_both_paths": 17.6,
        "test_scenes_with_obstacles_equal_on_both_paths": 2.5,
        "test_vector_exp_within_one_ulp_of_numpy": 2.0,
        "test_vector_log_within_one_ulp_of_numpy": 1.3,
    },
    "test_meshcat.py": {
        "test_meshcat_listens_on_localhost_only": 1.2,
        "test_with_html_the_commands_say_where_the_pages_are_not_a_server_that_is_gone": 9.1,
    },
    "test_mixture.py": {
        "test_em_matches_scikit_learn_from_the_same_start": 1.9,
    },
    "test_models.py": {
        "test_gripper_holds_object_against_gravity": 1.7,
        "test_object_dropped_into_the_bin_stays_in_it": 1.5,
        "test_object_rests_on_table": 4.5,
    },
    "test_object_models.py": {
        "test_a_hull_face_micrometres_wide_is_merged_away": 1.1,
        "test_centre_origin_rests_on_the_table_by_its_geometry": 1.7,
        "test_obj_without_normals_renders_and_user_files_stay": 1.8,
    },
    "test_packaging.py": {
        "test_the_core_commands_run_without_loading_drake": 3.7,
        "test_the_systems_package_hands_on_its_public_names_without_loading_drake": 4.7,
        "test_without_drake_the_simulation_commands_say_what_they_need": 1.1,
    },
    "test_peer_trials.py": {
        "test_a_peer_plans_on_the_same_draws_and_is_repeatable": 10.5,
        "test_an_antipodal_trial_grasps_the_glue_and_records_our_fields": 10.8,
    },
    "test_physics.py": {
        "test_a_retry_that_blows_up_is_its_physics_error_and_the_first_attempt_stands": 4.2,
        "test_a_retry_that_raises_leaves_the_first_attempt_standing": 3.8,
        "test_a_scene_that_blows_up_keeps_its_picks_and_says_where": 13.4,
        "test_a_trial_that_blows_up_on_the_approach_is_a_physics_error": 1.1,
    },
    "test_scenarios.py": {
        "test_a_scenario_that_names_only_its_objects_sees_them": 1.0,
        "test_any_sdf_file_can_be_the_object": 1.1,
        "test_camera_that_sees_no_object_gives_a_clean_no_grasp": 1.0,
        "test_every_scenario_loads_and_builds": 1.9,
    },
    "test_self_calibration.py": {
        "test_a_self_calibrated_trial_view_is_seeded_and_keeps_the_table2_draws": 6.4,
        "test_estimator_recovers_an_injected_error_from_a_rendered_view": 4.2,
        "test_self_calibration_takes_the_error_out_of_the_gripper_target": 2.1,
    },
    "test_speed_paths.py": {
        "test_openings_from_the_judge_equal_free_opening": 2.3,
    },
    "test_systems.py": {
        "test_every_object_is_segmented_and_grasped_on_the_simulated_camera": 1.4,
    },
    "test_trials.py": {
        "test_a_batch_runs_on_a_dask_local_cluster": 31.6,
        "test_a_failed_lift_is_tried_again_up_to_max_attempts": 11.0,
        "test_a_killed_batch_resumes_with_every_trial_once": 43.8,
        "test_a_kinematic_first_move_ends_on_the_trajectory_with_the_object_left_be": 1.1,
        "test_a_kinematic_first_move_stops_at_what_it_touches": 1.3,
        "test_a_runner_takes_the_stations_that_validation_built": 7.0,
        "test_a_trial_with_a_kinematic_first_move_grasps_as_the_simulated_one": 5.1,
        "test_an_easy_object_is_grasped_lifted_and_held": 4.7,
        "test_an_object_too_slippery_to_hold_is_judged_missed": 4.2,
        "test_an_unreachable_dask_scheduler_is_a_clear_error": 10.4,
        "test_calibration_error_makes_the_fingers_hit_the_object": 2.1,
        "test_killing_a_batch_leaves_no_worker_behind": 20.7,
        "test_no_grasp_when_the_object_is_wider_than_the_gripper": 1.5,
        "test_the_approach_check_does_not_depend_on_sampled_output_ports": 7.5,
        "test_the_grasp_motion_takes_the_turn_the_full_search_takes": 1.5,
    },
    "test_validation.py": {
        "test_a_batch_run_from_python_runs_on_the_stations_it_validated": 3.8,
        "test_an_output_that_is_a_file_ends_trials_at_once_with_status_2": 1.1,
        "test_the_console_script_prints_one_line_and_no_traceback": 2.4,
    },
}

# Top-level imports that make a test module's tests `sim`.
_DRAKE_MODULES = ("pydrake", "fgm_drake.systems")
_TESTS = Path(__file__).resolve().parent


def _is_drake(name: str) -> bool:
    return any(name == m or name.startswith(m + ".") for m in _DRAKE_MODULES)


def _imported_names(tree: ast.Module):
    """The modules a file imports at its top level (not inside functions)."""
    statements = list(tree.body)
    while statements:
        node = statements.pop()
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            statements += [child for child in ast.iter_child_nodes(node)
                           if isinstance(child, ast.stmt)]
            for handler in getattr(node, "handlers", []):
                statements += handler.body


@cache
def imports_drake(path: Path) -> bool:
    """Whether the Python file at ``path`` imports pydrake or
    fgm_drake.systems at its top level, or a helper module of tests/ that does."""
    for name in _imported_names(ast.parse(path.read_text(), str(path))):
        if _is_drake(name):
            return True
        helper = _TESTS / f"{name}.py"
        if helper.is_file() and helper != path and imports_drake(helper):
            return True
    return False


@cache
def functions_importing_drake(path: Path) -> frozenset[str]:
    """The names of the module-level functions (tests, fixtures) of the file
    at ``path`` that import pydrake or fgm_drake.systems in their body."""
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            for inner in ast.walk(node):
                imported = ([alias.name for alias in inner.names]
                            if isinstance(inner, ast.Import) else
                            [inner.module or ""] if isinstance(inner, ast.ImportFrom) else [])
                if any(_is_drake(name) for name in imported):
                    names.add(node.name)
    return frozenset(names)


def _needs_drake(item, path: Path) -> bool:
    if imports_drake(path):
        return True
    functions = functions_importing_drake(path)
    return bool(functions) and bool(
        functions & {getattr(item, "originalname", item.name), *item.fixturenames})


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config, items):
    listed = set()
    for item in items:
        path = Path(str(item.path))
        if path.suffix == ".py" and _needs_drake(item, path):
            item.add_marker(pytest.mark.sim)
        function = getattr(item, "originalname", item.name)
        if function in SLOW.get(path.name, ()):
            item.add_marker(pytest.mark.slow)
            listed.add((path.name, function))
    if config.args_source == pytest.Config.ArgsSource.TESTPATHS:  # the whole suite
        for module, functions in SLOW.items():
            for function in sorted(set(functions) - {f for m, f in listed if m == module}):
                warnings.warn(pytest.PytestWarning(
                    f"tests/conftest.py SLOW names {module}::{function}, which is no test: "
                    "rename or remove it"), stacklevel=1)
