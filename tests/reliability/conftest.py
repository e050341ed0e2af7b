"""Fixtures of the reliability suite (issue 17); the helpers live in ``rel.py`` (put on sys.path here)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))  # `import rel` in the test modules

import rel  # noqa: E402


@pytest.fixture(scope="session")
def samples(tmp_path_factory) -> dict[str, Path]:
    """Key -> path of a valid small file (or folder) of every format smartshapes reads."""
    return rel.make_samples(tmp_path_factory.mktemp("samples"))
