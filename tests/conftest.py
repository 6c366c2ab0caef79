"""Shared test configuration.

Hypothesis runs derandomised (the same examples every run, so CI is reproducible) and with no
per-example deadline (a loaded 2-core CI machine must not turn slowness into failures).

The planner kernels are compiled (or loaded from numba's on-disk cache) once at start-up, so a
daemon that a test starts as a subprocess loads them instead of compiling them while the test
waits for it.

Test tiers (docs/testing.md): :data:`TIERS` puts every test module in exactly one tier, marked
``unit`` (pure functions, no sockets or processes), ``integration`` (real loopback sockets, child
processes, whole in-process runs: seconds) or ``sil`` (the SIL processes, the browser, the wheel:
minutes). A test marked ``@pytest.mark.sil`` in a faster module, or listed in :data:`SIL_TESTS`,
is in the sil tier only.
``make test-fast`` runs ``-m "unit or integration"``; a module missing from the table fails
collection (tests/test_tiers.py checks the table against the files).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "seaguide",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "seaguide"))


UNIT, INTEGRATION, SIL = "unit", "integration", "sil"
#: test module -> tier (every tests/test_*.py is in exactly one)
TIERS: dict[str, str] = {
    "test_ais_bridge": UNIT,
    "test_ais_out": UNIT,
    "test_allocation": UNIT,
    "test_architecture": UNIT,
    "test_backstepping": UNIT,
    "test_bezier": UNIT,
    "test_bundled": UNIT,
    "test_bus_security": UNIT,
    "test_cse1_model": UNIT,
    "test_daemon_config": UNIT,
    "test_daemon_loop": UNIT,
    "test_dashboard_view_model": UNIT,
    "test_duties": UNIT,
    "test_encounters": UNIT,
    "test_evaluation_checks": UNIT,
    "test_evaluation_evaluate": UNIT,
    "test_evaluation_geometry": UNIT,
    "test_evaluation_onset": UNIT,
    "test_evaluation_params": UNIT,
    "test_evaluation_tracks": UNIT,
    "test_fleet": INTEGRATION,
    "test_frames": UNIT,
    "test_golden_planners": UNIT,
    "test_ingest_fairness": UNIT,
    "test_links_mavlink": UNIT,
    "test_lockstep": UNIT,
    "test_navigation_function": UNIT,
    "test_nf_kernels": UNIT,
    "test_obstacle_arrays": UNIT,
    "test_params": UNIT,
    "test_paths": UNIT,
    "test_planner_registry": UNIT,
    "test_random_set": UNIT,
    "test_readme": UNIT,
    "test_replay_calls": UNIT,
    "test_scenario": UNIT,
    "test_sf_kernels": UNIT,
    "test_sil_autopilot": UNIT,
    "test_sil_hardening": UNIT,
    "test_sil_rover": UNIT,
    "test_sil_protocol": UNIT,
    "test_standard_set": UNIT,
    "test_stepwise": UNIT,
    "test_stream_function": UNIT,
    "test_tiers": UNIT,
    "test_track_flood": UNIT,
    "test_track_table": UNIT,
    "test_vessel_profiles": UNIT,
    "test_wire": UNIT,
    "test_ais_e2e": INTEGRATION,
    "test_ais_sources": INTEGRATION,
    "test_bound_ports": INTEGRATION,
    "test_bus_tls": INTEGRATION,
    "test_recording": INTEGRATION,
    "test_daemon_lifecycle": INTEGRATION,
    "test_dashboard_hardening": INTEGRATION,
    "test_demo": INTEGRATION,
    "test_follow": INTEGRATION,
    "test_fuzz_daemon": INTEGRATION,
    "test_hostile_mavlink": INTEGRATION,
    "test_otter": INTEGRATION,
    "test_sil_fuzz": INTEGRATION,
    "test_sil_params": INTEGRATION,
    "test_sil_trust": INTEGRATION,
    "test_sil_watchdog": INTEGRATION,
    "test_telemetry_zenoh": INTEGRATION,
    "test_traffic_zenoh": INTEGRATION,
    "test_campaign": SIL,
    "test_recording_sil": SIL,
    "test_dashboard_browser": SIL,
    "test_scenario_suite": SIL,
    "test_sil_e2e": SIL,
    "test_sil_gcs_clients": SIL,
    "test_sil_gcs_ais": SIL,
    "test_sil_mavlink": SIL,
    "test_sim_run_cli": SIL,
    "test_wheel": SIL,
}

#: tests of faster modules that start a Python child process for a whole CLI run (seconds of
#: start-up and compilation each): sil tier, so ``make test-fast`` stays short
SIL_TESTS: dict[str, frozenset[str]] = {
    "test_follow": frozenset(
        {
            "test_cli_follow_default_path_reaches_goal_with_small_tracking_error",
            "test_cli_follow_writes_trajectory_csv_with_header_at_10_hz_or_more",
            "test_cli_follow_writes_png_plot",
            "test_cli_follow_prints_progress_to_stderr",
            "test_cli_follow_custom_waypoints_speed_and_time_limit",
            "test_cli_follow_not_reached_within_time_limit_exits_1",
            "test_cli_subprocess_bad_arguments_exit_2_with_one_error_line",
            "test_cli_without_subcommand_exits_2",
        }
    ),
}


def pytest_configure(config) -> None:
    from guidance_service import planners

    planners.warm_up()


def pytest_collection_modifyitems(config, items) -> None:
    """Mark each test with its module's tier (an explicit ``sil`` mark wins); a module with no
    tier fails collection."""
    untiered = set()
    for item in items:
        module = Path(str(item.fspath)).stem
        tier = TIERS.get(module)
        if tier is None:
            untiered.add(module)
        elif getattr(item, "originalname", item.name) in SIL_TESTS.get(module, ()):
            item.add_marker(pytest.mark.sil)
        elif item.get_closest_marker(SIL) is None:
            item.add_marker(getattr(pytest.mark, tier))
    if untiered:
        raise pytest.UsageError(
            f"test module(s) {', '.join(sorted(untiered))} have no tier: add them to tests/conftest.py TIERS"
        )
