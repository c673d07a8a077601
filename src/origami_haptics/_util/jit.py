"""The one numba decorator of the package.

Every compiled kernel uses it, so that all of them share one set of options: on-disk cache (keyed on every source
file of the package, see ``origami_haptics.__init__``), the GIL released while they run (the real-time loop's
writer and view threads keep running), and numpy's error model (a division by zero gives inf/nan, which the checked
callers test for, instead of raising inside a kernel).
"""

from __future__ import annotations

import numba as nb

__all__ = ["jit"]

jit = nb.njit(cache=True, nogil=True, error_model="numpy")
