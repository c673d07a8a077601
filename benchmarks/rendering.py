"""Rendering tick cost on the demos' scenes (goal ≤ 100 µs per tick): the surface demo's finger on the grounded block
(friction, torsion), the pick demo's world (two fingers and the dynamic block, one compiled call per tick), a
sphere and a 12-triangle mesh. The best of several repeats of the mean per tick (the least disturbed by other
processes on a shared machine); prints one line per scene.

    PYTHONPATH=src python benchmarks/rendering.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _per_tick(fn, n: int, repeats: int) -> float:
    fn(0)  # compile / warm up
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        runs.append((time.perf_counter() - t0) / n)
    return min(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    import origami_haptics as oh
    from origami_haptics.experiments.demos import pick_script, surface_script
    from origami_haptics.haptics.bodies import RigidBody, World
    from origami_haptics.haptics.rendering import Box, FingerContact, Material, Mesh, Plane, Scene, Sphere

    rate = oh.default_model().controller.rate
    repeats = 3 if args.quick else 7
    mat = Material(500.0, 2.0, 1.8)
    t, pos, rot, _, _ = surface_script(rate)
    scene = Scene((Box((0.0, 0.0, -0.02), (0.06, 0.06, 0.02), material=mat),))
    holder = {}

    def surface(k):
        if k == 0:
            holder["fc"] = FingerContact(scene, pos[0])
        holder["fc"].update(pos[k], rot[k])

    n = pos.shape[0]
    print(f"{'rendering tick, surface demo scene':<40}{_per_tick(surface, n, repeats) * 1e6:8.2f} µs   (≤ 100 µs)")

    t, index, thumb, _, _ = pick_script(rate)
    goals = np.stack([index, thumb], axis=1)
    R_index = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    R_thumb = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    dt = 1.0 / rate

    def pick(k):
        if k == 0:
            w = World((Plane(material=mat),), (RigidBody(Box((0.0, 0.0, 0.02), (0.02, 0.015, 0.02), material=mat),
                                                          mass=0.05),))
            w.add_finger(index[0])
            w.add_finger(thumb[0])
            holder["w"] = w
        holder["w"].tick(goals[k], [R_index, R_thumb], dt=dt)

    print(f"{'world tick, pick demo (2 fingers + body)':<40}{_per_tick(pick, goals.shape[0], repeats) * 1e6:8.2f} µs"
          "   (≤ 100 µs)")

    rng = np.random.default_rng(0)
    walk = np.array([0.0, 0.0, 0.012]) + np.cumsum(rng.normal(0, 2e-4, (4000, 3)), axis=0) * [1, 1, 0.3]
    walk[:, 2] = np.minimum(walk[:, 2], 0.012) - 0.004 * np.abs(np.sin(np.arange(4000) / 300))
    for name, obj in (("sphere (r 30 mm)", Sphere((0.0, 0.0, -0.03), 0.03, mat)),
                      ("12-triangle mesh", None)):
        if obj is None:
            import trimesh

            tm = trimesh.creation.box(extents=(0.12, 0.12, 0.04))
            tm.apply_translation((0, 0, -0.02))
            obj = Mesh(tm.vertices, tm.faces, mat)
        sc = Scene((obj,))

        def walk_tick(k, sc=sc):
            if k == 0:
                holder["fc"] = FingerContact(sc, [0.0, 0.0, 0.03])
            holder["fc"].update(walk[k], np.eye(3))

        print(f"{'rendering tick, ' + name:<40}{_per_tick(walk_tick, walk.shape[0], repeats) * 1e6:8.2f} µs")


if __name__ == "__main__":
    main()
