"""Loading a vendor's C library through ctypes, with errors that say what to install.

Both hardware drivers (Sensoray 826, trakSTAR ATC3DG) bind their vendor's documented C API the same way: find the
shared library (an explicit path, then an environment variable, then the names the vendor installs), then give
every function the driver calls its argument and return types, so a wrong argument is a Python error instead of a
corrupted stack.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from pathlib import Path

from origami_haptics.errors import OrigamiHapticsError, VendorLibraryError  # noqa: F401 - re-exported

__all__ = ["VendorLibraryError", "load_vendor_library"]


def load_vendor_library(
    what: str,
    *,
    explicit: str | os.PathLike | None,
    env_var: str,
    names: tuple[str, ...],
    install_hint: str,
    prototypes: dict[str, tuple[object, list]],
) -> ctypes.CDLL:
    """Load ``what``'s shared library and bind ``prototypes``.

    The search order is ``explicit``, the environment variable ``env_var``, then ``names`` through the system's
    library search (``ctypes.util.find_library`` and the loader's path).

    Parameters
    ----------
    what : str
        The library's name for messages ("Sensoray 826").
    explicit : str or os.PathLike or None
        A path given by the user; when set, nothing else is tried.
    env_var : str
        Environment variable that may hold the path.
    names : tuple of str
        Library names the vendor installs.
    install_hint : str
        What to install, for the message.
    prototypes : dict
        {function name: (restype, argtypes)} for every function the driver calls.

    Returns
    -------
    ctypes.CDLL
        The loaded library with every prototype bound.

    Raises
    ------
    VendorLibraryError
        Naming what was tried and ``install_hint`` when nothing loads, or the first missing function.
    """
    tried: list[str] = []
    candidates: list[str] = []
    if explicit is not None:
        candidates.append(str(explicit))
    elif os.environ.get(env_var):
        candidates.append(os.environ[env_var])
    else:
        for n in names:
            found = ctypes.util.find_library(n)
            candidates.extend([found] if found else [])
            candidates.append(f"lib{n}.so" if not n.startswith("lib") and "." not in n else n)
    lib = None
    for c in candidates:
        if ("/" in c or os.sep in c) and not Path(c).exists():
            tried.append(f"{c} (no such file)")
            continue
        try:
            lib = ctypes.CDLL(c)
            break
        except OSError as exc:
            tried.append(f"{c} ({exc})")
    if lib is None:
        raise VendorLibraryError(
            f"the {what} library could not be loaded; tried: {'; '.join(tried) or 'nothing'}. {install_hint} "
            f"Or point {env_var} at the library file."
        )
    for fname, (restype, argtypes) in prototypes.items():
        try:
            fn = getattr(lib, fname)
        except AttributeError:
            raise VendorLibraryError(
                f"{lib._name} has no function {fname}: it is not the {what} library, or too old a version. "
                f"{install_hint}"
            ) from None
        fn.restype = restype
        fn.argtypes = argtypes
    return lib
