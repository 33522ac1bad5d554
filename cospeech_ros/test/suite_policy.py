"""The suite's pytest plugin (the root conftest.py loads it): no silent skips in CI; what ran.

With CI=true a skipped test fails, except where the skip is one CI cannot avoid (ALLOWED_SKIPS):
the parity tests need ../shared and the ROS tests need rclpy, and a CI run that skipped them
would prove nothing the README claims. The one-line summary at the end says how many parity,
ROS and property tests passed, so a green run that skipped them does not look like a full one.
"""

from __future__ import annotations

import importlib.util
import os
from collections import Counter

import pytest

# test file -> the module whose absence makes its skip legitimate in CI
# (neither is among the PyPI ROS wheels)
ALLOWED_SKIPS = {'test_launch_pipeline.py': 'launch_testing', 'test_launch_lifecycle.py': 'ros2launch'}
ROS_MODULES = {'rclpy', 'std_msgs', 'sensor_msgs', 'trajectory_msgs', 'visualization_msgs',
               'diagnostic_msgs', 'cospeech_ros_msgs', 'launch_testing', 'ros_env', 'node_processes',
               'pipeline_checks'}
KINDS = {'parity': "parity against the authors' vectors", 'real_data': 'the real BEAT take',
         'ros': 'ROS tests', 'property': 'property tests'}
_kinds: dict[str, set[str]] = {}      # nodeid -> kinds
_outcomes: Counter = Counter()
_ran: Counter = Counter()
_passed: Counter = Counter()
_skips: list[str] = []


def in_ci() -> bool:
    return os.environ.get('CI', '').lower() in ('1', 'true', 'yes')


def skip_allowed(nodeid: str) -> bool:
    module = ALLOWED_SKIPS.get(nodeid.split('::')[0].rsplit('/', 1)[-1])
    return module is not None and importlib.util.find_spec(module) is None


def record_kind(nodeid: str, kind: str) -> None:
    """Called by inputs.shared_path when a test reads ../shared, so the summary counts
    the tests that really read the authors' vectors, not the ones meant to."""
    _kinds.setdefault(nodeid, set()).add(kind)


def current_nodeid() -> str | None:
    current = os.environ.get('PYTEST_CURRENT_TEST')
    return current.rsplit(' ', 1)[0] if current else None


def _uses_ros(module) -> bool:
    for value in vars(module).values():
        name = getattr(value, '__module__', None) or getattr(value, '__name__', '') or ''
        if isinstance(name, str) and name.split('.')[0] in ROS_MODULES:
            return True
    return False


def pytest_addoption(parser):
    parser.addoption('--ros-only', action='store_true',
                     help='run only the ROS tests (those that use rclpy, ROS messages or the nodes)')


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = getattr(item, 'module', None)    # launch_testing's items have none: they launch nodes
        if module is None or _uses_ros(module):
            record_kind(item.nodeid, 'ros')
        if getattr(getattr(item, 'obj', None), 'is_hypothesis_test', False):
            record_kind(item.nodeid, 'property')
    if config.getoption('--ros-only'):
        deselected = [item for item in items if 'ros' not in _kinds.get(item.nodeid, set())]
        config.hook.pytest_deselected(items=deselected)
        items[:] = [item for item in items if 'ros' in _kinds.get(item.nodeid, set())]


def _fail_skip_in_ci(report) -> None:
    if report.skipped and in_ci() and not hasattr(report, 'wasxfail') and not skip_allowed(report.nodeid):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = 'failed'
        report.longrepr = (f'skipped with CI=true, which CI does not allow ({reason}). CI must run '
                           f'every test: provide what it needs (../shared, rclpy) or list a '
                           f'legitimate skip in suite_policy.ALLOWED_SKIPS.')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    _fail_skip_in_ci(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    _fail_skip_in_ci(report)


def pytest_runtest_logreport(report):
    if report.when == 'call' or (report.when == 'setup' and report.outcome != 'passed'):
        kinds = _kinds.get(report.nodeid, set())
        for kind in kinds:
            _ran[kind] += 1
            _passed[kind] += report.passed
        if report.skipped:
            reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else ''
            _skips.append(f'{report.nodeid.split("::")[0].rsplit("/", 1)[-1]}: {reason}')


def pytest_collectreport(report):
    if report.skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else ''
        _skips.append(f'{report.nodeid.rsplit("/", 1)[-1]} (whole module): {reason}')


def pytest_terminal_summary(terminalreporter):
    parts = [f'{KINDS[k]} {_passed[k]}/{_ran[k]} passed' for k in KINDS]
    skipped = f'; skipped {len(_skips)}: ' + '; '.join(sorted(set(_skips))) if _skips else '; nothing skipped'
    ci = ' (CI=true: skips fail)' if in_ci() else ''
    terminalreporter.write_line(f'what ran{ci}: ' + ', '.join(parts) + skipped)
