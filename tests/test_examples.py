"""Every ``ohd`` command of the README runs on the shipped examples, and docs/formats.md shows those examples.

The commands are read from README.md's fenced ```bash blocks (so README and test cannot drift), and run in order
in one scratch folder that holds a copy of ``examples/`` (and, for README lines that name a file without the
folder, a copy of each example at the top level). Commands that need the real hardware are skipped; the two
long protocols (``ohd reproduce`` without ``--quick`` and the full ``ohd bandwidth``) run only with
OHD_SLOW_EXAMPLES=1 (their quick forms are covered by test_report.py and test_simulation.py).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import tomllib
from pathlib import Path

import pytest

from origami_haptics.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
README = ROOT / "README.md"
FORMATS = ROOT / "docs" / "formats.md"


def readme_commands() -> list[list[str]]:
    """The argument lists of every ``ohd ...`` command in README.md's ```bash blocks, in order."""
    cmds = []
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8"), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                argv = shlex.split(part, comments=True)
                if argv and argv[0] == "ohd":
                    cmds.append(argv[1:])
    return cmds


COMMANDS = readme_commands()

# The commands share one working folder (a module fixture) and later ones read what earlier ones wrote (``study
# analyse`` the ``study run`` data): with -n auto they all run on one worker, in order (--dist loadgroup), and first
# (heavy, conftest.py), since together they are the suite's longest unit.
pytestmark = [pytest.mark.xdist_group("readme"), pytest.mark.heavy]


def _needs_hardware(argv: list[str]) -> bool:
    return "s826" in argv or "trakstar" in argv


def _slow(argv: list[str]) -> bool:
    return (argv[0] == "reproduce" and "--quick" not in argv) or argv == ["bandwidth"]


def test_the_readme_has_commands():
    assert len(COMMANDS) >= 10 and ["model", "show"] in COMMANDS


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A folder with examples/ and a flat copy of each example; the commands run with it as working folder."""
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(EXAMPLES, d / "examples")
    for f in EXAMPLES.iterdir():
        if f.is_file():
            shutil.copy(f, d / f.name)
    old = Path.cwd()
    os.chdir(d)
    yield d
    os.chdir(old)


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: "ohd " + " ".join(a))
def test_readme_command(scratch, capsys, argv):
    if _needs_hardware(argv):
        pytest.skip("needs the real device (Sensoray 826 / trakSTAR)")
    if _slow(argv) and not os.environ.get("OHD_SLOW_EXAMPLES"):
        pytest.skip("long protocol; set OHD_SLOW_EXAMPLES=1 to run it")
    run_argv = list(argv)
    if argv[0] == "run" and "--max-missed" not in argv:
        # the loop's timing on a shared test machine is not what this test checks (test_runtime.py does)
        run_argv += ["--max-missed", "1000000000"]
    code = main(run_argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if argv[0] == "stop":  # no run is going on in the scratch folder: a clean one-line refusal
        assert code == 1 and "no running ohd run" in err
        return
    assert code == 0, err


# ----------------------------------------------------------------------------------- docs/formats.md


def _doc_blocks() -> list[tuple[str, str, str]]:
    """(kind, target, content) of every block of formats.md preceded by an ``<!-- kind: target -->`` marker."""
    text = FORMATS.read_text(encoding="utf-8")
    return [(k, t.strip(), c) for k, t, c in
            re.findall(r"<!-- (example|head|check): (.*?) -->\n```\w*\n(.*?)```", text, re.S)]


def test_every_example_is_documented():
    documented = {t for k, t, _ in _doc_blocks() if k in ("example", "head")}
    assert documented == {f"examples/{f.name}" for f in EXAMPLES.iterdir() if f.is_file()}
    # the bridge's client examples are explained for client writers in docs/bridge.md
    bridge_doc = (ROOT / "docs" / "bridge.md").read_text(encoding="utf-8")
    for f in (EXAMPLES / "bridge").iterdir():
        assert f"examples/bridge/{f.name}" in bridge_doc, f.name


@pytest.mark.parametrize("kind, target, content", [b for b in _doc_blocks() if b[0] in ("example", "head")],
                         ids=lambda v: v if isinstance(v, str) and v.startswith("examples/") else "")
def test_documented_examples_are_the_files(kind, target, content):
    text = (ROOT / target).read_text(encoding="utf-8")
    if kind == "example":
        assert content == text
    else:
        assert text.startswith(content) and len(content.splitlines()) >= 4


def test_documented_complete_model_loads(tmp_path):
    import origami_haptics as oh

    (block,) = [c for k, t, c in _doc_blocks() if k == "check" and t == "model"]
    f = tmp_path / "m.toml"
    f.write_text(block, encoding="utf-8")
    assert oh.load_model(f).name == "paper-device"


def test_documented_json_scene_is_the_toml_scene(tmp_path):
    (block,) = [c for k, t, c in _doc_blocks() if k == "check" and t == "scene-json"]
    assert json.loads(block) == tomllib.loads((EXAMPLES / "scene.toml").read_text(encoding="utf-8"))
    from origami_haptics.haptics.bodies import load_world

    f = tmp_path / "scene.json"
    f.write_text(block, encoding="utf-8")
    world = load_world(f)
    assert len(world.bodies) == 1


def test_every_example_loads():
    import numpy as np

    import origami_haptics as oh
    from origami_haptics._util.tables import read_table
    from origami_haptics.device.calibration import load_calibration
    from origami_haptics.experiments.characterisation import force_table, read_force_log, read_pose_log
    from origami_haptics.haptics.bodies import load_world
    from origami_haptics.haptics.frames import load_frames
    from origami_haptics.haptics.recording import read_finger_samples

    assert oh.load_model(EXAMPLES / "long_rods.toml").geometry.rod_length == 0.018
    assert read_table(EXAMPLES / "poses.csv", ("x_mm", "y_mm", "z_mm", "theta_deg")).data.shape == (4, 4)
    assert read_table(EXAMPLES / "legs.csv", ("q1_deg", "q2_deg", "q3_deg", "q4_deg")).data.shape == (3, 4)
    world = load_world(EXAMPLES / "scene.toml")
    assert len(world.bodies) == 1
    frames = load_frames(EXAMPLES / "frames.toml")
    assert np.allclose(frames.world_from_tracker.t, [0.3, 0, 0])
    f = read_finger_samples(EXAMPLES / "finger.csv")
    assert f.shape == (200, 8) and np.max(np.abs(f[:, 1:4])) < 0.05  # metres
    cal = load_calibration(EXAMPLES / "calibration.toml", device_id="lab-01")
    assert cal.fixture_pose == (0.0, 0.0, -0.031, 0.0)
    table = force_table(read_force_log(EXAMPLES / "force_log.csv"))
    assert all(len(v) == 3 for v in table.maxima.values())
    log = read_pose_log(EXAMPLES / "pose_log.csv")
    assert np.allclose(log.position[:, 2], -0.0235)


# ----------------------------------------------------------------------------------- README python blocks

PYTHON_BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_the_readme_has_python_examples():
    assert len(PYTHON_BLOCKS) >= 3


@pytest.mark.parametrize("code", PYTHON_BLOCKS, ids=lambda c: c.strip().splitlines()[-1][:40])
def test_readme_python_block(tmp_path, code):
    # each block runs on its own in a fresh interpreter, as a reader would paste it
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
