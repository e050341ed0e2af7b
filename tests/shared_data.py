"""Where the shared real data lives (``$SMARTSHAPES_SHARED`` or ``<repo>/../shared``).

Importable from any test module (``from shared_data import require_shared``): the tests folder is
on pytest's ``pythonpath``. Under ``CI=true`` a missing data set is a failure, elsewhere a skip.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARTIFACTS = REPO / "test-artifacts"


def shared_root() -> Path:
    """The shared folder (holding ``data/``), from ``SMARTSHAPES_SHARED`` or ``<repo>/../shared``."""
    env = os.environ.get("SMARTSHAPES_SHARED")
    if env:
        p = Path(env)
        # accept either the shared folder itself or its data/ subfolder
        return p.parent if p.name == "data" else p
    return REPO.parent / "shared"


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def require_shared(*parts: str) -> Path:
    """Path to ``shared/data/<parts...>``; fail under CI, skip elsewhere, when it is missing."""
    path = shared_root().joinpath("data", *parts)
    if not path.exists():
        msg = f"shared data set missing: {path} (set SMARTSHAPES_SHARED to the folder holding data/)"
        if in_ci():
            pytest.fail(msg)
        pytest.skip(msg)
    return path
