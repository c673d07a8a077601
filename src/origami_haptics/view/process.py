"""The view in its own process, so that nothing it does (serving the page, packing messages, Python's GIL) can
delay the haptic loop: the loop's process only writes frames into a :class:`~origami_haptics.view.channel.FrameChannel`
and reads targets from an :class:`~origami_haptics.view.channel.InputChannel`."""

from __future__ import annotations

import multiprocessing as mp
import os
import time

from origami_haptics.errors import ViewError
from origami_haptics.view.channel import FrameChannel, FrameLayout, InputChannel
from origami_haptics.view.spec import SceneSpec

__all__ = ["ViewProcess"]


def _serve(spec: SceneSpec, frame_name: str, input_name: str, host: str, port: int, token: str | None, rate: float,
           conn: object, stop: object) -> None:
    """Body of the view process: build the server (and the token's proxy), then redraw the newest frame at ``rate``
    until told to stop."""
    import signal

    from origami_haptics.view.proxy import serve_view

    # SIGTERM (to the process group: `kill -- -PGID`, a service manager) ends the loop below, so that the finally
    # block frees the channels: killed by the default action, the child would leave them to the resource tracker
    # (a plain flag: the handler runs between two bytecodes of this thread, which may hold the Event's lock)
    term = [False]
    signal.signal(signal.SIGTERM, lambda *_: term.__setitem__(0, True))
    layout = FrameLayout(spec.n_fingers, len(spec.bodies))
    frames = FrameChannel(layout, rate, name=frame_name)
    inputs = InputChannel(input_name)
    try:
        server, proxy, url, page_port = serve_view(
            spec, host=host, port=port, token=token,
            on_target=lambda pose, grip, counters: inputs.publish(pose, grip, counters))
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))  # type: ignore[attr-defined]
        return
    conn.send(("ok", url, page_port))  # type: ignore[attr-defined]
    parent = os.getppid()
    period = 1.0 / rate
    try:
        while not term[0] and not stop.is_set() and os.getppid() == parent:  # type: ignore[attr-defined]
            f = frames.poll()
            if f is not None:
                server.show(f)
            time.sleep(period)
    finally:
        if proxy is not None:
            proxy.close()
        server.close()
        frames.close()
        inputs.close()


class ViewProcess:
    """Start the view for ``spec`` in a child process (spawned: no state of the loop's process is inherited).

    Parameters
    ----------
    spec : SceneSpec
    host : str — bind address: loopback without a token; with one, the address of the authenticating proxy
        (:mod:`origami_haptics.view.proxy`)
    port : int — 0 picks a free port
    token : str or None — the shared token the page must carry (None: loopback only, no token)
    rate : float [Hz] — frames per second, 30–60
    timeout : float [s] — how long the child may take to come up

    Attributes
    ----------
    frames : FrameChannel — call ``frames.offer(record, finger_quat, stats)`` every tick
    inputs : InputChannel — ``inputs.latest()`` gives the page's sanitised target, if new
    url : str — with a token, the token is in it: print it once
    """

    def __init__(self, spec: SceneSpec, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 rate: float = 60.0, timeout: float = 30.0) -> None:
        self.spec = spec
        self.frames = FrameChannel(FrameLayout(spec.n_fingers, len(spec.bodies)), rate)
        self.inputs = InputChannel()
        ctx = mp.get_context("spawn")
        parent_conn, child_conn = ctx.Pipe(duplex=False)
        self._stop = ctx.Event()
        self._proc = ctx.Process(target=_serve, name="ohd-view", daemon=True,
                                 args=(spec, self.frames.slot.name, self.inputs.slot.name, host, port, token,
                                       rate, child_conn, self._stop))
        try:
            self._start(parent_conn, timeout)
        except BaseException:  # a SIGTERM or Ctrl-C while it starts: free the channels and the child
            self.close()
            raise

    def _start(self, parent_conn: object, timeout: float) -> None:
        """Start the child and wait for its address (or its error)."""
        self._proc.start()
        deadline = time.monotonic() + timeout
        while not parent_conn.poll(0.05):  # type: ignore[attr-defined]
            if not self._proc.is_alive() or time.monotonic() > deadline:
                code = self._proc.exitcode
                raise ViewError(f"the view process did not start within {timeout:g} s" if code is None else
                                f"the view process ended at start (exit code {code}); scripts that start a view "
                                "need the `if __name__ == \"__main__\":` guard (the view process is spawned)")
        msg = parent_conn.recv()  # type: ignore[attr-defined]
        if msg[0] != "ok":
            raise ViewError(f"the view could not start: {msg[1]}")
        self.url, self.port = msg[1], int(msg[2])

    @property
    def alive(self) -> bool:
        """Whether the view process runs."""
        return self._proc.is_alive()

    def close(self, timeout: float = 5.0) -> None:
        """Stop the view process and free the channels.

        Parameters
        ----------
        timeout : float
            How long to wait for the process at each step (join, then after terminate) [s].
        """
        self._stop.set()
        if self._proc.pid is not None:  # started (a start cut short by a signal may not have)
            self._proc.join(timeout)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout)
        self.frames.close()
        self.inputs.close()

    def __enter__(self) -> "ViewProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
