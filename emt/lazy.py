"""Lazy public names of a package (PEP 562), shared by :mod:`emt` and :mod:`sweep`.

A package lists ``{public name: submodule}``; a name is imported from its submodule on
first access and then cached in the package's namespace, so importing the package (e.g. for
``apsam --help``) does not import numba or scipy.optimize. No public name may equal a
submodule's name: once that submodule is imported its attribute would shadow the name.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable, Callable]:
    """Module-level ``__getattr__`` and ``__dir__`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Public name -> submodule (relative to ``package``) defining it.

    Returns
    -------
    (__getattr__, __dir__)
        To assign to the package's ``__getattr__`` and ``__dir__``.
    """

    def __getattr__(name):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        vars(sys.modules[package])[name] = value
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
