"""smartshapes: interactive design of complex 3D objects and animations that keep their coherency.

An implementation of U. Vimont's 2016 thesis "Novel methods for the interactive design of complex
objects and animations": complex objects (``core``), replaceable substructures (``parts``),
Worldbrush (``worldbrush``), deformation grammars (``grammars``), waterfall scenes
(``waterfalls``) and fluid sculpting (``fluids``), with a CLI and a browser editor (``editor``).

Importing the package is cheap: tools and their heavy dependencies load on first use.
"""

from smartshapes.errors import (
    BadFile,
    BadInput,
    EditorError,
    IncoherentObject,
    MissingFile,
    SmartShapesError,
    UnsupportedFormat,
)

__version__ = "0.1.0"

# before any tool imports numba: its kernel cache must have a writable folder (see core.runtime)
from smartshapes.core.runtime import configure_numba_cache as _configure_numba_cache  # noqa: E402

_configure_numba_cache()

__all__ = [
    "__version__",
    "SmartShapesError",
    "BadInput",
    "BadFile",
    "MissingFile",
    "UnsupportedFormat",
    "IncoherentObject",
    "EditorError",
]
