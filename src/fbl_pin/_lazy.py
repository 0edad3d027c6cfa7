"""Public names of a package imported on first use (PEP 562), so importing it is cheap.

A package lists each name with the module (relative to the package) that defines it and
gets the module-level ``__getattr__`` and ``__dir__`` from :func:`lazy_names`; type checkers
see the same names through imports under ``TYPE_CHECKING``. ``import fbl_pin`` then loads
no sub-module, and ``from fbl_pin.sim.loop import simulate`` does not load MuJoCo, SciPy
or Matplotlib through the package's ``__init__``.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_names(
    package: str, table: Mapping[str, str], public: Iterable[str] = ()
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    table : mapping of str to str
        Public name -> module that defines it, relative to the package (``"sim.loop"``).
    public : iterable of str
        The package's ``__all__``, listed by ``dir()`` as well.

    Returns
    -------
    tuple of callable
        ``(__getattr__, __dir__)`` to assign at the package's module level. A resolved
        name is stored in the package's namespace, so later uses are plain look-ups.
    """
    names = sorted(set(table) | set(public))

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            # A sub-module not imported yet (``fbl_pin.sim`` after ``import fbl_pin``), as
            # an eager package would have it.
            if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}"):
                return importlib.import_module(f".{name}", package)
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
