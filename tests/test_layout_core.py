"""One of each (issue 22): one paced loop, one loop-statistics record, one shape-kind code in the package.

The paced loop had been written three times (``ohd run``, the bridge, the live view), its statistics three times and
the shape kind three ways; these tests fail when a second one appears. They read the sources (ast), run nothing.
"""

from __future__ import annotations

import ast
import pathlib

import origami_haptics

SRC = pathlib.Path(origami_haptics.__file__).parent

# Timed loops that are not the haptic loop, each with the reason it is not: (file, function).
NOT_HAPTIC_LOOPS = {
    ("bridge/netproc.py", "_stream"): "the network process's state stream to one application (asyncio, no pipeline)",
    ("view/replay.py", "serve"): "the replay page's 30 Hz redraw of a recorded log (no pipeline)",
    ("view/process.py", "_serve"): "the view process's redraw of the frames the loop offers (another process)",
    ("device/runlog_process.py", "_writer"): "the log-writer process's flush of the shared ring (another process)",
}


def _modules():
    for p in sorted(SRC.rglob("*.py")):
        yield p.relative_to(SRC).as_posix(), ast.parse(p.read_text(encoding="utf-8"))


def _names(node: ast.AST) -> set:
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Attribute):
            out.add(n.attr)
        elif isinstance(n, ast.Name):
            out.add(n.id)
    return out


def test_one_paced_loop() -> None:
    """A `while` loop that waits on a clock (sleep, a sleeper to a deadline) lives in control/loop.py alone."""
    found = []
    for rel, tree in _modules():
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if not isinstance(node, ast.While):
                    continue
                names = _names(node)
                waits = bool(names & {"sleep", "sleep_until", "clock_nanosleep"})
                clocked = bool(names & {"perf_counter", "monotonic", "time", "deadline"})
                if waits and clocked and rel != "control/loop.py" and (rel, fn.name) not in NOT_HAPTIC_LOOPS:
                    found.append(f"{rel}:{node.lineno} in {fn.name}()")
    assert not found, ("a second paced loop: extend control.loop.PacedLoop with a hook instead (or, if it paces no "
                       f"haptic tick, add it to NOT_HAPTIC_LOOPS with the reason): {found}")


def test_the_allowed_timed_loops_still_exist() -> None:
    """The allow-list names real functions (a stale entry would let a new loop of the same name in)."""
    defined = {(rel, n.name) for rel, tree in _modules() for n in ast.walk(tree)
               if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    assert set(NOT_HAPTIC_LOOPS) <= defined


def test_one_class_of_each_core_concept() -> None:
    owners = {"LoopStats": "control/loopstats.py", "LoopMeter": "control/loopstats.py", "PacedLoop": "control/loop.py",
              "ShapeKind": "haptics/kinds.py", "LoopClock": None}
    seen: dict = {}
    for rel, tree in _modules():
        for n in ast.walk(tree):
            if isinstance(n, ast.ClassDef) and n.name in owners:
                seen.setdefault(n.name, []).append(rel)
    for name, owner in owners.items():
        assert seen.get(name, []) == ([] if owner is None else [owner]), f"{name} defined in {seen.get(name)}"


def test_shape_kinds_come_from_the_enum() -> None:
    """No module codes a shape kind as a bare number: the kernels' constants are the enum's values."""
    from origami_haptics.haptics import _body_kernels as BK
    from origami_haptics.haptics import _geometry as G
    from origami_haptics.haptics.kinds import ShapeKind

    assert (G.PLANE, G.SPHERE, G.BOX, G.MESH) == tuple(int(k) for k in ShapeKind)
    assert BK._BOX == float(ShapeKind.BOX)
    src = (SRC / "control/fingers.py").read_text(encoding="utf-8")
    assert "isinstance(o, Box) else" not in src  # the old 1 / 2 / 0 coding of the moved objects


def test_shape_kind_round_trips_its_label() -> None:
    import pytest

    from origami_haptics.errors import InputError
    from origami_haptics.haptics.kinds import ShapeKind
    from origami_haptics.haptics.rendering import Box, Mesh, Plane, Sphere

    for k in ShapeKind:
        assert ShapeKind.from_label(k.label) is k
    assert [ShapeKind.of(o) for o in (Plane(), Sphere((0, 0, 0), 0.01), Box((0, 0, 0), (0.01, 0.01, 0.01)))] == \
        [ShapeKind.PLANE, ShapeKind.SPHERE, ShapeKind.BOX]
    assert Mesh.__name__.lower() == ShapeKind.MESH.label
    with pytest.raises(InputError, match="cylinder"):
        ShapeKind.from_label("cylinder")
