"""Compiled inner loops (numba), each with a NumPy twin that gives the same result.

A module writes its hot loop as a plain Python function in the subset numba compiles and marks
it with :func:`kernel`; the call site asks ``k.compiled()`` and runs the NumPy code when that is
None. A kernel may call the other kernels of its module by name (compiled, they call each
other's machine code). numba compiles a kernel on first use and caches the machine code in
``__pycache__`` beside the module (or in the user's cache folder when that is not writable), so
later processes load it in milliseconds.

The NumPy code runs instead when numba is not installed or cannot compile here, when the
environment variable ``VLMEXPLORE_JIT`` is ``0``, or inside :func:`numpy_only` (tests compare the
two). Every kernel computes the same integers and the same float operations in the same order as
its NumPy twin, so results are bit for bit the same (``tests/test_jit_kernels.py``).
"""

from __future__ import annotations

import os
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_STATE: dict[str, Any] = {"off": None, "numba": None}


def _off() -> bool:
    off = _STATE["off"]
    if off is None:
        off = os.environ.get("VLMEXPLORE_JIT", "1").strip().lower() in ("0", "false", "no", "off")
        if not off:
            try:
                import numba
            except Exception:  # noqa: BLE001 - numba missing or broken here: the NumPy code runs
                off = True
            else:
                _STATE["numba"] = numba
        _STATE["off"] = off
    return bool(off)


def enabled() -> bool:
    """Whether compiled kernels are used in this process."""
    return not _off()


@contextmanager
def numpy_only() -> Iterator[None]:
    """Within the block every kernel reports None, so the NumPy code runs."""
    was = _off()
    _STATE["off"] = True
    try:
        yield
    finally:
        _STATE["off"] = was


_REGISTRY: list[Kernel] = []


class Kernel:
    """A function compiled on first use; :meth:`compiled` is None where the NumPy code must run.

    ``warm`` gives arguments of the types the real calls pass: :func:`warm_up` calls the kernel
    with them, so that loading its machine code (a few milliseconds) happens before a timed run."""

    def __init__(self, fn: Callable[..., Any], warm: Callable[[], tuple[Any, ...]] | None = None) -> None:
        self.py_func = fn
        self.warm = warm
        _REGISTRY.append(self)
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__
        self._compiled: Any = None
        self._failed = False

    def compiled(self) -> Any:
        if _STATE["off"] is not False and _off():
            return None
        if self._compiled is None and not self._failed:
            numba = _STATE["numba"]
            try:
                fn = self._calling_compiled()
                try:
                    self._compiled = numba.njit(cache=True, nogil=True)(fn)
                except RuntimeError:  # no cache locator (read-only install): compile in each process
                    self._compiled = numba.njit(nogil=True)(fn)
            except Exception:  # noqa: BLE001 - this kernel cannot compile here: keep the NumPy code
                self._failed = True
        return self._compiled

    def _calling_compiled(self) -> Callable[..., Any]:
        """``py_func``, where a kernel that it calls (a global of its module) is the compiled one.

        A kernel may call the kernels defined above it in its own module (numba's cache keys on
        the module's file, so an edit of either recompiles both)."""
        fn = self.py_func
        called = {name: k for name in fn.__code__.co_names
                  if isinstance(k := fn.__globals__.get(name), Kernel) and k is not self}
        if not called:
            return fn
        scope = dict(fn.__globals__)
        for name, k in called.items():
            scope[name] = k.compiled()
            if scope[name] is None:
                raise RuntimeError(f"kernel {name} did not compile")
        out = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__, fn.__closure__)
        out.__qualname__ = fn.__qualname__
        return out


def kernel(fn: Callable[..., Any] | None = None, *,
           warm: Callable[[], tuple[Any, ...]] | None = None) -> Any:
    """Mark ``fn`` (numba-compilable Python) as a kernel: ``@kernel`` or ``@kernel(warm=...)``."""
    if fn is None:
        return lambda f: Kernel(f, warm)
    return Kernel(fn, warm)


def warm_up() -> None:
    """Load (or compile) every imported kernel that says how to call it."""
    for k in _REGISTRY:
        if k.warm is not None:
            fn = k.compiled()
            if fn is not None:
                fn(*k.warm())
