"""Test-wide fixtures: where the shared real data lives, and artefact folders.

The real data sets are never copied into the repository: tests read them from
``$SMARTSHAPES_SHARED`` or ``<repo>/../shared``. Under ``CI=true`` a missing data set is a failure,
elsewhere it is a skip with the reason.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hypothesis import HealthCheck, settings

from shared_data import ARTIFACTS, REPO, in_ci, require_shared, shared_root  # noqa: F401

# CI explores a fixed set of examples (reproducible runs); local runs explore new ones each time.
settings.register_profile("ci", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if in_ci() else "dev")


@pytest.fixture(scope="session")
def shared():
    """Callable fixture: ``shared("terrain", "hugo_site.asc")`` -> Path (fails under CI if missing)."""
    return require_shared


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for screenshots and other outputs a human may want to look at (gitignored)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


# --- under CI nothing may be skipped silently ---------------------------------------------------


@pytest.fixture(scope="session")
def ball_tracks(tmp_path_factory):
    """Three procedural ball tracks saved as GLB + graph JSON; their paths (the batch-variation tests, here and on Dask)."""
    from smartshapes.examples.assemblies import ball_track
    from smartshapes.parts.assembly import save_assembly

    d = tmp_path_factory.mktemp("tracks")
    return [str(save_assembly(ball_track(s), d / f"track{s}")[0]) for s in range(3)]


def pytest_sessionfinish(session, exitstatus):
    """Under ``CI=true`` a skipped test fails the run: CI must exercise everything (browser included)."""
    if not in_ci():
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter else []
    # a docstring whose every example is marked +SKIP (it needs a server, a cluster or shared data
    # at a path of the reader's) is documentation, not a test left out: it does not fail CI
    skipped = [rep for rep in skipped if not (isinstance(rep.longrepr, tuple) and "skipped by +SKIP" in str(rep.longrepr[-1]))]
    if skipped and session.exitstatus == 0:
        if reporter:
            reporter.write_line(f"CI=true: {len(skipped)} test(s) were skipped; under CI that is a failure", red=True)
            for rep in skipped[:20]:
                reporter.write_line(f"  skipped: {rep.nodeid}: {rep.longrepr[-1] if isinstance(rep.longrepr, tuple) else rep.longrepr}")
        session.exitstatus = 1
