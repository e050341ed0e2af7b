"""Fixtures of the parts tests."""

from __future__ import annotations

import pytest

from parts.helpers import model_path


@pytest.fixture(scope="session")
def ldraw_pair():
    """The two tractors (20 and 57 parts) as assemblies."""
    from smartshapes.parts.assembly import load_assembly

    return load_assembly(model_path("tractor")), load_assembly(model_path("eb"))
