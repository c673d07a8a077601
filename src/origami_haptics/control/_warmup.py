"""The warm-up of a :class:`control.fingers.FingerScene` (its :meth:`~control.fingers.FingerScene.warm_up`): every
rendering path a tick can reach, run once on a deep copy of the scene before the loop starts."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["warm_scene"]


def warm_scene(live: object, n_fingers: int = 2) -> int:
    """Press, shear, twist and lift a finger on every object of a copy of ``live`` (a FingerScene), move its
    kinematic objects while touched, and take its records (the method's docstring says why).

    Parameters
    ----------
    live : control.fingers.FingerScene
        The scene to warm (not touched: a deep copy is driven).
    n_fingers : int
        Fingers to render (≥ 1).

    Returns
    -------
    int
        Ticks rendered on the copy.
    """
    import copy

    from origami_haptics.haptics.rendering import Plane

    scene = copy.deepcopy(live)
    w = scene.world
    objs = list(w.grounded) + [b.shape_now() for b in w.bodies]
    if not objs:
        return 0
    r = live.radius
    eye = [1.0, 0.0, 0.0, 0.0]
    wrench = np.zeros(4)
    ticks = 0
    far = [math.nan] * 7
    nf = max(1, int(n_fingers))
    for index, obj in enumerate(objs):
        if isinstance(obj, Plane):
            a, u = np.asarray(obj.point, float), np.asarray(obj.normal, float)
        else:
            a = np.asarray(getattr(obj, "centre", None) if hasattr(obj, "centre")
                           else np.asarray(obj.vertices, float).mean(axis=0), float)
            u = np.array([0.0, 0.0, 1.0])
        touch = _touch_point(w.scene, a, u, r)
        if touch is None:
            continue
        path = [touch + u * s for s in np.linspace(0.002, -0.002, 12)]  # in from 2 mm out, 2 mm deep
        path += [path[-1] + np.array([dx, 0.0, 0.0]) for dx in np.linspace(0.0, 0.004, 8)]  # shear: stick, slip
        path += [path[-1]] * 8  # twist in place (below)
        path += [touch + u * s for s in np.linspace(-0.002, 0.004, 6)]  # lift off
        for k, x in enumerate(path):
            ang = 0.0 if not 20 <= k < 28 else 0.15 * (k - 19)
            qrow = [x[0], x[1], x[2], math.cos(ang / 2), 0.0, 0.0, math.sin(ang / 2)]
            fingers = [qrow] + [far if k < 6 else [x[0] + 1.0, x[1] + 1.0, x[2] + 1.0, *eye]] * (nf - 1)
            t = ticks * live.period
            if k == 14 and index < len(w.grounded) and scene._kind[index] is not None:
                c = np.asarray(obj.centre, float)
                scene.set_object_pose(index, np.array([*c, 1.0, 0.0, 0.0, 0.0]),
                                      np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.1]), t)
            scene.render(np.array(fingers, dtype=float), t, wrench)
            ticks += 1
        scene.record()
    return ticks


def _touch_point(scene: object, anchor: np.ndarray, u: np.ndarray, radius: float) -> np.ndarray | None:
    """The fingertip centre on the line ``anchor + s u`` (s > 0) where it first touches the scene coming from
    outside (signed distance = ``radius``), by bisection; None if the line never leaves the scene within 1 m."""
    lo, hi = 0.0, 1e-3
    while scene.nearest(anchor + u * hi)[0] < radius + 1e-4:
        lo, hi = hi, hi * 2.0
        if hi > 1.0:
            return None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if scene.nearest(anchor + u * mid)[0] < radius:
            lo = mid
        else:
            hi = mid
    return anchor + u * hi

