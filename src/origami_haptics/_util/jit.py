"""The package's two numba decorators.

Both share one set of options: on-disk cache (keyed on every source file of the package, see
``origami_haptics.__init__``) and numpy's error model (a division by zero gives inf/nan, which the checked callers
test for, instead of raising inside a kernel). They differ in the GIL:

* :data:`jit` keeps it. The kernels of the haptic tick (rendering, bodies, PID, plant, encoders, the pose
  projection) run microseconds each; releasing the GIL at each of them would hand it to any other thread that waits
  for it (a bridge's sender or builder, the live view, a log writer), and the loop would then wait for that thread
  to give it back (up to the interpreter's switch interval) ~20 times a tick. Measured on the bridge with a 90 Hz
  client: the tick's median 235–247 µs and p99 534–674 µs with every kernel releasing the GIL, against 140 µs /
  245 µs alone. Holding it, the tick runs through and the other threads run while the loop sleeps.
* :data:`jit_batch` releases it, for the array-level kernels that run long over many poses or designs (IK, Jacobian,
  FK and capability over grids, the workspace box search, the closed-loop simulation of a whole run, the batched
  design evaluation), so that threads (e.g. a design sweep on thread workers) run them in parallel.
"""

from __future__ import annotations

import numba as nb

__all__ = ["jit", "jit_batch", "dispatchers", "signature_counts"]

_DISPATCHERS: list = []  # every kernel made by the two decorators, in the order their modules were imported


def _decorator(doc: str, **options: object):  # noqa: ANN202
    njit = nb.njit(**options)

    def wrap(fn):  # noqa: ANN001, ANN202
        d = njit(fn)
        _DISPATCHERS.append(d)
        return d

    wrap.__doc__ = doc
    return wrap


_DOC = """Compile a {what} (numba, disk cache, numpy's error model, {gil}; module docstring).

Parameters
----------
fn : callable
    The kernel's Python source.

Returns
-------
numba dispatcher
    Registered for :func:`signature_counts`.
"""
jit = _decorator(_DOC.format(what="per-tick kernel", gil="keeps the GIL"), cache=True, nogil=False,
                 error_model="numpy")
jit_batch = _decorator(_DOC.format(what="batch kernel", gil="releases the GIL"), cache=True, nogil=True,
                       error_model="numpy")


def dispatchers() -> tuple:
    """Every compiled kernel of the package imported so far (numba dispatchers).

    Returns
    -------
    tuple of numba.core.registry.CPUDispatcher
    """
    return tuple(_DISPATCHERS)


def signature_counts() -> dict:
    """How many compiled signatures each imported kernel holds now (compiled, or loaded from the disk cache): a
    real-time loop whose ticks change this after its warm-up compiled or loaded code inside a tick.

    Returns
    -------
    dict
        ``module.qualname`` → number of signatures; kernels not yet imported are absent.
    """
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.signatures) for d in _DISPATCHERS}
