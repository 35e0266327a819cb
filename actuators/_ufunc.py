"""numpy ufuncs of the actuators' compiled scalar laws, built when first called.

Each law of Eq. 3–13 is written once, as an ``@njit`` scalar function in its component's module;
the kernels inline it. The component classes take numpy arrays, so each module also wraps its
laws as ufuncs: ``@ufunc`` on a small function that calls the scalar law makes it a numba
``@vectorize`` ufunc over float64 arguments (cached on disk like the kernels). numba builds a
ufunc with explicit signatures at once, which costs about 0.1 s per ufunc even from the cache, so
the ufunc is built on its first call instead of at import.
"""

from __future__ import annotations

import inspect

__all__ = ["ufunc"]


class _LazyUfunc:
    def __init__(self, fn) -> None:
        self._fn = fn
        n = len(inspect.signature(fn).parameters)
        self._signature = f"float64({', '.join(['float64'] * n)})"
        self._built = None
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__

    def __call__(self, *args):
        if self._built is None:
            from numba import vectorize

            self._built = vectorize([self._signature], cache=True)(self._fn)
        return self._built(*args)


def ufunc(fn) -> _LazyUfunc:
    """``fn`` (float64 arguments, one float64 result) as a numpy ufunc built on first call."""
    return _LazyUfunc(fn)
