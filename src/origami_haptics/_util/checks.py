"""Argument checks shared by the public functions: shapes and finiteness, with messages that name the argument."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["as_vectors", "read_toml"]


def as_vectors(value: object, name: str, width: int = 4) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(..., width)``, or raise ``ValueError`` naming ``name``.

    Parameters
    ----------
    value : array_like
        Input of shape ``(..., width)``.
    name : str
        Argument name used in the error message.
    width : int
        Required size of the last axis.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value  # the common case, without a copy
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be an array of numbers with last axis {width}: {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != width:
        raise ValueError(f"{name} must have shape (..., {width}), got shape {arr.shape}")
    # For the small arrays of real-time calls a Python loop beats numpy's per-call overhead.
    finite = all(map(math.isfinite, arr.ravel().tolist())) if arr.size <= 64 else bool(np.isfinite(arr).all())
    if not finite:
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite, got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return arr


def read_toml(path: object, what: str) -> dict:
    """The TOML file at ``path`` as a dict; ValueError naming the file if it cannot be read or parsed (``what``
    says which kind of file, for the message)."""
    import tomllib
    from pathlib import Path

    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"cannot read {what} file {p}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p} is not a valid TOML file: {exc}") from None
