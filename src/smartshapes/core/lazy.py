"""Package attributes that load on first use (PEP 562): one mechanism for ``core`` and every tool package.

A package lists which of its submodules defines each public name; ``import smartshapes.<tool>``
then costs nothing, and the first access to a name imports its submodule (this is what keeps
``smartshapes --help`` and a tool's ``--help`` under 0.3 s). The value is cached in the package's
namespace, so later accesses are plain attribute reads.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any

__all__ = ["lazy_package"]


def lazy_package(
    package: str, names: Mapping[str, str], namespace: MutableMapping[str, Any], *, submodules: bool = False
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping name -> submodule
        The submodule (relative to ``package``) that defines each lazily loaded name.
    namespace : dict
        The package's ``globals()``: a loaded name is stored there.
    submodules : bool
        Also resolve any other non-private submodule as an attribute (``smartshapes.fluids.tools``
        works without importing it first, as when the package imported every submodule).
    """

    def __getattr__(name: str) -> Any:
        mod = names.get(name)
        if mod is None:
            if submodules and not name.startswith("_") and importlib.util.find_spec(f"{package}.{name}") is not None:
                return importlib.import_module(f"{package}.{name}")
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{mod}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
