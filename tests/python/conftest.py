"""pytest fixtures and hooks only: the odt and odt-dev binaries and the real test data from the environment tests/run
sets, and the end-of-run report of the cases checks skipped. Shared helpers live in their own modules
(geometry, odt_cli, node_harness, distance_checks, skip_report)."""
import os
import pathlib

import pytest

import skip_report


def _env_path(name):
    value = os.environ.get(name)
    if not value:
        pytest.exit(f"{name} is not set: run the tests through tests/run", returncode=2)
    return pathlib.Path(value)


@pytest.fixture(scope="session")
def odt_bin():
    return _env_path("ODT_BIN")


@pytest.fixture(scope="session")
def odt_dev_bin():
    """The developers' binary (odt-dev: the CDR round trip the wire tests use)."""
    return _env_path("ODT_DEV_BIN")


@pytest.fixture(scope="session")
def robot_data():
    """The directory that holds the `example-robot-data` package (for package:// URIs)."""
    return _env_path("ODT_TEST_DATA") / "example-robot-data"


@pytest.fixture(scope="session")
def pcl_scan():
    """The PCL tutorial's organized 640x480 stereo scan (binary_compressed, NaN holes)."""
    return _env_path("ODT_TEST_DATA") / "pcl" / "table_scene_mug_stereo_textured.pcd"


@pytest.fixture(scope="session")
def hpp_meshes():
    """The meshes of `hpp-environments` (real scene structures)."""
    return _env_path("ODT_TEST_DATA") / "hpp-environments"


def pytest_terminal_summary(terminalreporter):
    """Every case a check left undecided, by test: a passing run shows what it did not check."""
    skipped = skip_report.skipped()
    terminalreporter.section("cases skipped by checks (undecidable by the reference)")
    for (test, what), count in skipped.items():
        terminalreporter.write_line(f"{count:6d}  {test}: {what}")
    tests = {test for test, _what in skipped}
    terminalreporter.write_line(f"total: {sum(skipped.values())} cases skipped in {len(tests)} tests")
