"""The backend registry (issue 22): a new backend is one registration; the command line offers it and its options
without importing a driver; unknown names are refused with the registered ones listed."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.device import backends as B
from origami_haptics.errors import InputError


class FakeBackend:
    """A stand-in backend class that only records how it was made."""

    def __init__(self, model: object, **kw: object) -> None:
        self.model, self.kw = model, kw


@pytest.fixture
def fake():
    spec = B.register_backend(B.BackendSpec(
        "fake", "a test stand-in", f"{__name__}:FakeBackend",
        options=(B.Option("--fake-port", "port", "its port", int, 7),), hardware=True,
        calibration=lambda cal: {"signs": cal.current_signs}))
    try:
        yield spec
    finally:
        B._REGISTRY.pop("fake")


def test_the_two_backends_are_registered_sim_first() -> None:
    assert B.backend_names()[:2] == ("sim", "s826")
    assert not B.backend_spec("sim").hardware and B.backend_spec("s826").hardware


def test_unknown_backend_lists_the_registered_ones() -> None:
    with pytest.raises(InputError, match=r"unknown backend 'usb'.*'sim'.*'s826'"):
        B.make_backend("usb", oh.default_model())


def test_a_registered_backend_gets_its_options_and_calibration(fake) -> None:
    p = argparse.ArgumentParser()
    B.add_backend_options(p)
    args = p.parse_args(["--backend", "fake", "--fake-port", "9"])
    assert B.backend_kwargs(args) == {"port": 9}

    class Cal:
        current_signs = (1, -1, 1, 1)

    be = B.make_backend("fake", "model", calibration=Cal(), **B.backend_kwargs(args))
    assert isinstance(be, FakeBackend) and be.kw == {"port": 9, "signs": (1, -1, 1, 1)}
    # an option given explicitly wins over the calibration's
    assert B.make_backend("fake", "m", calibration=Cal(), signs=(1, 1, 1, 1)).kw["signs"] == (1, 1, 1, 1)


def test_names_and_options_are_taken_once(fake) -> None:
    with pytest.raises(InputError, match="registered already"):
        B.register_backend(B.BackendSpec("fake", "again", "x:y"))
    with pytest.raises(InputError, match="--fake-port"):
        B.register_backend(B.BackendSpec("other", "clash", "x:y", options=(B.Option("--fake-port", "p", "h"),)))


def test_ohd_run_offers_a_registered_backend(fake) -> None:
    from origami_haptics.cli.main import build_parser

    args = build_parser().parse_args(["run", "--backend", "fake", "--fake-port", "3", "--duration", "1"])
    assert args.backend == "fake" and args.port == 3


def test_make_backend_sim_is_the_simulated_device() -> None:
    from origami_haptics.sim.backend import SimulatedBackend

    m = oh.default_model()
    be = B.make_backend("sim", m, start_pose=np.array(m.limits.neutral_pose))
    assert isinstance(be, SimulatedBackend)
