"""The bridge on the simulated device (``ohd bridge``): a :class:`BridgeCore` whose pipelines are
:func:`origami_haptics.sim.simulated_pipeline` s, and a server for it.

The simulated device has no tracker: the application sends the finger poses (``fingers`` messages, in the tracker
frame) as a virtual tracker would. The plant runs in simulated time, one period per tick, paced by the server's
loop thread at the pipeline's rate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from origami_haptics.bridge.core import BridgeCore
from origami_haptics.bridge.schema import Limits

if TYPE_CHECKING:
    from origami_haptics.bridge.server import BridgeServer
    from origami_haptics.model.params import DeviceModel

__all__ = ["simulated_core", "serve_simulated", "warm_up"]


def simulated_core(model: "DeviceModel | None" = None, *, n_fingers: int = 1, **pipeline_kw: object) -> BridgeCore:
    """A bridge core on the simulated device.

    Parameters
    ----------
    model : DeviceModel, optional
        Default: the paper's device.
    n_fingers : int
        Fingers the application reports.
    **pipeline_kw
        To :func:`origami_haptics.sim.simulated_pipeline` (hold, fade, feedforward, ...).

    Returns
    -------
    BridgeCore
        Each scene gets a fresh simulated pipeline (homed, enabled, at the neutral pose, pad resting on the tactor);
        its ``fade`` bound is the pipeline's hold + fade + 50 ms.
    """
    from origami_haptics.model.params import default_model
    from origami_haptics.sim import simulated_pipeline

    m = default_model() if model is None else model

    def make(world: object) -> object:
        return simulated_pipeline(m, world, **pipeline_kw)

    probe = make(None)
    rate = float(probe.rate)
    hold, fade = float(getattr(probe, "hold", 0.0)), float(getattr(probe, "fade", 0.0))
    probe.close()
    return BridgeCore(make, rate=rate, n_fingers=n_fingers, fade=hold + fade + 0.05)


def warm_up(core: BridgeCore) -> None:
    """Compile the rendering and control kernels before serving (numba compiles on first use: seconds that would
    otherwise stall the first scene's ticks and, holding the GIL, the server's builder and sender threads too).

    Parameters
    ----------
    core : BridgeCore
        Its pipeline factory is run on small scenes of each kind (grounded only; with a dynamic body; direct).
    """
    import numpy as np

    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import Box, Plane

    from origami_haptics.haptics.rendering import Scene, Sphere

    finger = np.array([0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0])  # starts 2 mm above the box, ends 2 mm in
    worlds = [Scene((Plane(), Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02)), Sphere((0.3, 0.0, 0.02), 0.01))),
              World([Plane(), Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02))],
                    [RigidBody(Box((0.3, 0.0, 0.02), (0.02, 0.015, 0.02)), mass=0.05)])]
    for world in worlds:
        p = core.make_pipeline(world)
        try:
            p.set_object_pose(1, np.array([0.0, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0]), None)
            for k in range(20):
                f = finger.copy()
                f[2] -= 0.0002 * k
                p.step(np.stack([f] + [np.full(7, np.nan)] * (core.n_fingers - 1)), None)
        finally:
            p.stop()
            p.close()
    d = core.make_pipeline(None)
    try:
        d.command_wrench(np.zeros(4), lifetime=0.01)
        for _ in range(5):
            d.step(None)
    finally:
        d.stop()
        d.close()


def serve_simulated(model: "DeviceModel | None" = None, *, host: str = "127.0.0.1", port: int = 8765,
                    token: str | None = None, limits: Limits = Limits(), n_fingers: int = 1, lsl: bool = False,
                    warm: bool = True, allow_origins: tuple = (), loop_setup: object | None = None,
                    **pipeline_kw: object) -> "BridgeServer":
    """A started bridge server on the simulated device.

    Parameters
    ----------
    model : DeviceModel, optional
        Default: the paper's device.
    host, port, token, limits, allow_origins
        As :class:`~origami_haptics.bridge.server.BridgeServer` (loopback, port 8765, no token by default).
    n_fingers : int
        Fingers the application reports.
    lsl : bool
        Lab Streaming Layer outlets (need the ``[lab]`` extra).
    warm : bool
        Compile the kernels before listening (:func:`warm_up`).
    loop_setup : callable, optional
        Called first in the loop thread (real-time scheduling: :class:`~origami_haptics.bridge.server.BridgeServer`).
    **pipeline_kw
        To :func:`origami_haptics.sim.simulated_pipeline`.

    Returns
    -------
    BridgeServer
        Started; its :attr:`~BridgeServer.address` is where to connect.
    """
    from origami_haptics.bridge.server import BridgeServer

    core = simulated_core(model, n_fingers=n_fingers, **pipeline_kw)
    if warm:
        warm_up(core)
    outlets = None
    if lsl:
        from origami_haptics.bridge.lsl import LabStreams

        outlets = LabStreams(n_fingers=n_fingers)
    server = BridgeServer(core, host=host, port=port, token=token, limits=limits, lsl=outlets,
                          allow_origins=allow_origins, loop_setup=loop_setup)
    server.start()
    return server
