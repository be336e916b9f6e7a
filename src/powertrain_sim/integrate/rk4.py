"""One classical RK4 step, generic in the right-hand side, for compiled loops.

``step(f, t, x, h, args)`` returns the state one step of ``h`` after time ``t`` for
dx/dt = f(t, x, args). The state ``x`` is a tuple of floats and ``f(t, x, args)`` a jitted
function returning the derivative as a tuple of the same length; ``args`` is whatever
``f`` needs (an array, a tuple of an array and floats), passed through untouched.

Call ``step`` from a jitted loop with ``f`` a jitted function named there (a global of the
calling module): numba compiles and inlines ``step`` for that ``f``, so the loop makes no
indirect call and still caches on disk (functions handed in from Python would be
compiled again in every process, see ``kernel.py``).

Why tuples, not arrays written in place: a state in a tuple lives in registers. With
arrays (x, four stage arrays, a scratch state) the compiler must assume that any of them
may alias the parameter array ``f`` reads, reloads after every store and cannot share
sin(psi) between the two midpoint stages; measured on the SDOF sweep (70 ns a step with
the loop written out by hand for that model) the array form of a generic step took
130-260 ns a step, this one 55 ns. The tuple arithmetic is generated for each state
length at compile time (``_axpy``, ``_combine``), so it is unrolled like hand-written code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .._jit import njit, on_realize

State = tuple[float, ...]


def _axpy(x: State, a: float, k: State) -> State:
    """x + a k, element by element (Python; compiled code uses the overload below)."""
    return tuple(xi + a * ki for xi, ki in zip(x, k, strict=True))


def _combine(x: State, c: float, k1: State, k2: State, k3: State, k4: State) -> State:
    """x + c (k1 + 2 k2 + 2 k3 + k4), element by element."""
    return tuple(xi + c * (a + 2.0 * b + 2.0 * d + e)
                 for xi, a, b, d, e in zip(x, k1, k2, k3, k4, strict=True))


def _generate(name: str, params: str, element: str, n: int) -> Callable[..., State]:
    """A function of ``params`` returning the tuple of ``element`` for i = 0..n-1."""
    body = "".join(element.format(i=i) + ", " for i in range(n))
    namespace: dict[str, Any] = {}
    exec(f"def {name}({params}):\n    return ({body})\n", namespace)
    return namespace[name]


def _register_overloads() -> None:
    """The compiled versions of ``_axpy`` and ``_combine``: registered once numba is
    imported (``_jit.on_realize``), before any kernel that calls them is typed."""
    from numba.extending import overload

    # No annotations on the overloads: numba compares their parameters, annotations
    # included, with those of the generated implementation.
    @overload(_axpy, inline="always")
    def _axpy_overload(x, a, k):
        return _generate("axpy", "x, a, k", "x[{i}] + a * k[{i}]", len(x))

    @overload(_combine, inline="always")
    def _combine_overload(x, c, k1, k2, k3, k4):
        return _generate("combine", "x, c, k1, k2, k3, k4",
                         "x[{i}] + c * (k1[{i}] + 2.0 * k2[{i}] + 2.0 * k3[{i}] + k4[{i}])",
                         len(x))


on_realize(_register_overloads)


@njit(cache=True, inline="always", error_model="numpy")
def step(f: Any, t: float, x: State, h: float, args: Any) -> State:
    """x(t + h) from x(t) by classical RK4 (stages at t, t + h/2, t + h/2, t + h)."""
    half = 0.5 * h
    k1 = f(t, x, args)
    k2 = f(t + half, _axpy(x, half, k1), args)
    k3 = f(t + half, _axpy(x, half, k2), args)
    k4 = f(t + h, _axpy(x, h, k3), args)
    return _combine(x, h / 6.0, k1, k2, k3, k4)
