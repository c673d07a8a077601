"""The backend registry: name → factory and its command-line options (issue 22: a new DAQ card touched six files).

A backend is registered once here with what it needs: how to build it from a model (and a calibration), the options
``ohd run`` / ``ohd calibrate`` offer for it, how those options become the factory's keywords, and whether it drives
real hardware (then it needs a calibration). ``ohd`` builds its ``--backend`` choices and options from this table
without importing any driver (the factories are named by import path and loaded only when used), so the command
line stays light. A new DAQ card: a driver module beside :mod:`device.s826` (its error table there too) and one
:func:`register_backend` call.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from origami_haptics.errors import InputError

if TYPE_CHECKING:
    import argparse

    from origami_haptics.control.haptic import Backend
    from origami_haptics.model.params import DeviceModel

__all__ = ["BackendSpec", "Option", "register_backend", "backend_names", "backend_spec", "make_backend",
           "add_backend_options", "backend_kwargs"]


@dataclass(frozen=True)
class Option:
    """One command-line option of a backend (the arguments of ``argparse.add_argument``).

    Attributes
    ----------
    flag : str
        E.g. ``"--board"``.
    dest : str
        The factory keyword it fills.
    help : str
    type : callable or None
    default : object
    metavar : str or None
    """

    flag: str
    dest: str
    help: str
    type: Callable | None = None
    default: object = None
    metavar: str | None = None


@dataclass(frozen=True)
class BackendSpec:
    """A registered backend.

    Attributes
    ----------
    name : str
        What ``--backend`` takes.
    description : str
        One line for ``--help``.
    factory : str
        ``"module:attribute"`` of ``factory(model, **kw) -> Backend``, imported only when a backend is made.
    options : tuple of Option
        Its command-line options.
    hardware : bool
        It drives real hardware (needs a calibration, asks the operator at the fixture).
    calibration : callable, optional
        ``calibration(cal) -> dict`` of factory keywords taken from a :class:`device.calibration.Calibration`.
    """

    name: str
    description: str
    factory: str
    options: tuple = ()
    hardware: bool = False
    calibration: Callable | None = None

    def load(self) -> Callable:
        """The factory itself (imports its module).

        Returns
        -------
        callable
            ``factory(model, **kw) -> Backend``.
        """
        mod, _, attr = self.factory.partition(":")
        return getattr(importlib.import_module(mod), attr)


_REGISTRY: dict[str, BackendSpec] = {}


def register_backend(spec: BackendSpec) -> BackendSpec:
    """Add a backend (a name taken twice is refused).

    Parameters
    ----------
    spec : BackendSpec

    Returns
    -------
    BackendSpec
    """
    if spec.name in _REGISTRY:
        raise InputError(f"a backend named {spec.name!r} is registered already")
    flags = {o.flag for s in _REGISTRY.values() for o in s.options}
    clash = flags & {o.flag for o in spec.options}
    if clash:
        raise InputError(f"backend {spec.name!r}: option(s) {sorted(clash)} belong to another backend")
    _REGISTRY[spec.name] = spec
    return spec


def backend_names() -> tuple:
    """The registered names, in the order registered (the first is the default).

    Returns
    -------
    tuple of str
    """
    return tuple(_REGISTRY)


def backend_spec(name: str) -> BackendSpec:
    """The backend called ``name``.

    Parameters
    ----------
    name : str

    Returns
    -------
    BackendSpec

    Raises
    ------
    InputError
        For a name not registered (the message lists the registered ones).
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(f"{s.name!r} ({s.description})" for s in _REGISTRY.values())
        raise InputError(f"unknown backend {name!r}: choose {known}") from None


def make_backend(name: str, model: "DeviceModel", *, calibration: object | None = None, **kw: object) -> "Backend":
    """The backend called ``name`` for ``model``; a hardware backend takes its wiring from ``calibration``.

    Parameters
    ----------
    name : str
        A registered name (:func:`backend_names`: ``"sim"``, ``"s826"``, ...).
    model : DeviceModel
    calibration : Calibration, optional
    **kw : object
        Passed to the factory (keywords given win over the calibration's).

    Returns
    -------
    Backend
    """
    spec = backend_spec(name)
    if calibration is not None and spec.calibration is not None:
        for k, v in spec.calibration(calibration).items():
            kw.setdefault(k, v)
    return spec.load()(model, **kw)


def add_backend_options(parser: "argparse.ArgumentParser") -> None:
    """``--backend`` with the registered names, and every backend's own options.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    names = backend_names()
    parser.add_argument("--backend", choices=names, default=names[0],
                        help="; ".join(f"{s.name}: {s.description}" for s in _REGISTRY.values())
                        + f" (default {names[0]})")
    for s in _REGISTRY.values():
        for o in s.options:
            kw = {"dest": o.dest, "help": f"{o.help} (--backend {s.name})", "default": o.default}
            if o.type is not None:
                kw["type"] = o.type
            if o.metavar is not None:
                kw["metavar"] = o.metavar
            parser.add_argument(o.flag, **kw)


def backend_kwargs(args: "argparse.Namespace") -> dict:
    """The chosen backend's factory keywords from parsed options (those left at None are not passed).

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    dict
    """
    spec = backend_spec(args.backend)
    out = {}
    for o in spec.options:
        v = getattr(args, o.dest, None)
        if v is not None:
            out[o.dest] = v
    return out


def _s826_wiring(cal: object) -> dict:
    return {"current_signs": cal.current_signs, "encoder_signs": cal.encoder_signs, "dac_offsets": cal.dac_offsets}


register_backend(BackendSpec("sim", "the simulated device", "origami_haptics.sim.backend:SimulatedBackend"))
register_backend(BackendSpec(
    "s826", "the real device on a Sensoray 826 board", "origami_haptics.device.s826:S826Backend",
    options=(Option("--board", "board", "826 board number (its ID switches)", int, 0),
             Option("--s826-lib", "library", "the 826 library (default $OHD_S826_LIB, then lib826_64.so)",
                    metavar="PATH")),
    hardware=True, calibration=_s826_wiring))
