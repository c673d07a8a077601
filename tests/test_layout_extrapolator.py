"""One owner of the motion of moved objects between updates (issue 22, "one extrapolator"): the pipeline's
:class:`origami_haptics.control.fingers.KinematicTrack`. The bridge (a higher layer) uses it through
``HapticPipeline.set_object_pose``; a second extrapolator anywhere in the package fails here."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "origami_haptics"
OWNER = SRC / "control" / "fingers.py"


def _classes():
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                methods = {n.name for n in node.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
                yield path, node.name, methods


def test_kinematic_track_is_defined_once_in_control():
    where = [(p, name) for p, name, _ in _classes() if name == "KinematicTrack"]
    assert where == [(OWNER, "KinematicTrack")], where
    assert not (SRC / "bridge" / "interp.py").exists()


def test_no_second_extrapolator_of_moved_objects():
    # an extrapolator samples a pose at a time and takes updates: a class with both, or one named for it
    suspects = [(p.relative_to(SRC).as_posix(), name) for p, name, methods in _classes()
                if ({"sample", "update"} <= methods or any(w in name.lower() for w in ("extrapol", "interp")))
                and not (p == OWNER and name == "KinematicTrack")]
    assert suspects == [], f"a second extrapolator of moved objects: {suspects} (use control.fingers.KinematicTrack)"


def test_the_bridge_moves_objects_only_through_the_pipeline():
    for path in (SRC / "bridge").glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "move_object(" not in text and "KinematicTrack(" not in text, path.name
