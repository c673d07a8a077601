"""The builder's side of the bridge core: each message checked against the scene before it (the one the messages
prepared so far refer to) and what is heavy built off the loop thread — a scene and its pipeline, a mode switch
(:class:`Preparer`, the base of :class:`~origami_haptics.bridge.core.BridgeCore`); a hello starts a new session here
too, so that what follows it refers to its empty world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_haptics.bridge.scene import BuiltScene, build_scene
from origami_haptics.bridge.schema import ErrorCode, FrameMsg, Heartbeat, Hello, ModeMsg, PoseMsg, SceneMsg, WrenchMsg
from origami_haptics.errors import BridgeProtocolError

__all__ = ["Preparer"]


@dataclass(frozen=True)
class _Prepared:
    """A scene with its pipeline, or a switch to direct wrench mode, built off the loop thread."""

    built: BuiltScene | None
    pipeline: object
    mode: str
    rendered: object = None  # the world the pipeline renders for this scene (a core that swaps worlds in one pipeline)


class Preparer:
    """Checks and builds (see the module docstring). Needs ``make_pipeline``, ``rate``, ``_latest`` (the last scene
    prepared) and ``_next_mode`` (the mode once what is prepared is applied), set by the core."""

    # ------------------------------------------------------------------------------------------- as messages come

    def prepare(self, msg: object) -> object:
        """Check a message against the present scene and build what is heavy (scenes and mode switches: the server's builder thread, never the loop's).

        Parameters
        ----------
        msg : object
            A message from :func:`schema.decode`.

        Returns
        -------
        object
            What :meth:`apply` takes: the message, or a prepared scene or mode switch with its pipeline.

        Raises
        ------
        BridgeProtocolError
            An unknown or non-kinematic object id, a bad frame rotation, a scene the renderer refuses.
        """
        if isinstance(msg, Hello):  # a new session: what follows refers to its (empty) world, not the last one's
            self._latest, self._next_mode = None, "render"
            return msg
        if isinstance(msg, SceneMsg):
            return self.prepare_scene(msg)
        if isinstance(msg, ModeMsg):
            if msg.mode == self._next_mode:
                return Heartbeat()  # nothing to switch
            if msg.mode == "render" and self._latest is None:
                raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, "mode render needs a scene first")
            self._next_mode = msg.mode
            if msg.mode == "wrench":
                return _Prepared(None, self.make_pipeline(None), "wrench")
            built = build_scene(self._latest.source, self.rate)  # a fresh world: the last one was rendered (and moved) before
            self._latest = built
            return _Prepared(built, self.make_pipeline(built.world), "render")
        if isinstance(msg, WrenchMsg) and self._next_mode != "wrench":
            raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, "a wrench needs direct mode: send "
                                                                 "{\"type\": \"mode\", \"mode\": \"wrench\"} first")
        if isinstance(msg, PoseMsg):
            b = self._latest
            for u in msg.updates:
                if b is None or u.id not in b.index:
                    raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"pose update for unknown object id {u.id!r}")
                if u.id not in b.kinematic:
                    raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"object {u.id!r} is not kinematic: "
                                                                         "only kinematic objects take pose updates")
        if isinstance(msg, FrameMsg):
            from origami_haptics.haptics.frames import Transform

            try:
                Transform(np.array(msg.rotation), np.array(msg.translation))
            except ValueError as exc:
                raise BridgeProtocolError(ErrorCode.BAD_VALUE.value, f"frame: {exc}") from None
        return msg

    def prepare_scene(self, msg: SceneMsg) -> _Prepared:
        """Build a scene and the pipeline that renders it (the server's builder thread).

        Parameters
        ----------
        msg : SceneMsg

        Returns
        -------
        object
            The prepared scene, for :meth:`apply`.

        Raises
        ------
        BridgeProtocolError
            ``bad_value`` (the haptics loaders refuse an object) or ``scene`` (the pipeline refuses the scene).
        """
        built = build_scene(msg, self.rate)
        try:
            pipe = self.make_pipeline(built.world)
        except ValueError as exc:
            raise BridgeProtocolError(ErrorCode.SCENE.value, f"the renderer refuses the scene: {exc}") from None
        self._latest = built
        self._next_mode = "render"
        return _Prepared(built, pipe, "render")

