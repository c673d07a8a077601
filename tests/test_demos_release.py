"""Issue 26 item 4: the surface demo's release starts with torsion on the pad that nothing commands (achieved Mz
above the desired zero). The cause, pinned here: the tactor follows its target late (the position loop), and the
motors' dry friction, before the gearhead, adds to that lag and holds the tactor within a dead band once the
command stops. Not a slipping pad (a bonded pad gives the same), the rate limit (2 rad/s against ≈ 20°/s) or the
measurement (the encoders' θ equals the plant's to 0.01°): those were ruled out in the investigation."""

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from origami_haptics.experiments.demos import run_surface_demo
from origami_haptics.paper.demo_compare import compare_demo, friction_dead_band
from origami_haptics.sim.backend import simulated_pipeline

README = Path(__file__).parents[1] / "README.md"


def _no_friction(model):
    return replace(model, motor=replace(model.motor, coulomb_friction=0.0))


def _torsion_to_zero(model) -> tuple[float, float]:
    """Direct commands: Fz 1 N, Mz ramped in to −3.9 N·mm, held, ramped back to zero and held there 0.5 s. The
    tactor's true θ [rad] and the pad's Mz [N·m] at the end."""
    pipe = simulated_pipeline(model, None, feedforward=True)
    for t in np.arange(0.0, 4.5, 1.0 / pipe.rate):
        u_in, u_out = np.clip(t - 1.0, 0.0, 1.0), np.clip(t - 3.0, 0.0, 1.0)
        mz = -3.9e-3 * 0.5 * (1 - math.cos(math.pi * u_in)) * 0.5 * (1 + math.cos(math.pi * u_out))
        pipe.command_wrench([0.0, 0.0, min(t / 0.8, 1.0), mz])
        pipe.step()
    plant = pipe.backend.plant
    return float(plant.pose[3] - model.limits.neutral_pose[3]), float(plant.fingerpad_wrench()[3])


def test_dry_friction_holds_the_tactor_off_a_zero_torsion_command(model):
    theta, mz = _torsion_to_zero(model)
    lo, hi = friction_dead_band(model)[:, 3]
    assert 0.9 * lo < abs(theta) < hi  # stuck inside the model's dead band, not at its target
    assert abs(mz) > 0.1e-3
    theta0, mz0 = _torsion_to_zero(_no_friction(model))
    assert abs(theta0) < math.radians(0.02) and abs(mz0) < 0.01e-3  # without friction it comes back
    m = re.search(r"held at zero leaves the tactor\s+([\d.]+)°\s+off\s+\(([\d.]+)\s+N·mm\)", README.read_text("utf-8"))
    assert m, "README: the held-at-zero torsion sentence"
    assert float(m.group(1)) == round(math.degrees(abs(theta)), 2) and float(m.group(2)) == round(abs(mz) * 1e3, 2)
    m = re.search(r"inside the model's\s+([\d.]+)–([\d.]+)° dead band", README.read_text("utf-8"))
    assert m and (float(m.group(1)), float(m.group(2))) == (round(math.degrees(lo), 2), round(math.degrees(hi), 2))


def _release_mz(model, res) -> dict:
    return next(r for r in compare_demo(model, res)["phases"] if r["phase"] == "release" and r["component"] == "Mz")


@pytest.mark.heavy
def test_surface_release_torsion_is_carried_in_from_the_twist(model):
    res = run_surface_demo(model)
    row = _release_mz(model, res)
    start = np.argmax(res.t >= row["window_s"][0])
    assert row["desired_peak"] < 0.2 and row["achieved_peak"] > 0.2  # N·mm: none commanded, some received
    assert abs(res.achieved[start, 3]) * 1e3 == pytest.approx(row["achieved_peak"])  # the peak is at the start
    why = "; ".join(row["reasons"])
    lag = float(re.search(r"followed the desired (\d+) ms late", why).group(1))
    assert "carried in" in why and 10 <= lag <= 100
    theta = float(re.search(r"the tactor ([+-][\d.]+)° off", why).group(1))
    assert theta == pytest.approx(math.degrees(res.achieved[start, 3] / model.fingerpad.torsional_stiffness), abs=0.006)
    m = re.search(r"At the release \(10 s\)\s+the pad still receives\s+([\d.]+)\s+N·mm.*?follows its target\s+(\d+)\s+ms"
                  r"\s+late.*?is\s+([\d.]+)°\s+behind", README.read_text("utf-8"), re.S)
    assert m, "README: the release torsion sentence"
    assert (float(m.group(1)), float(m.group(2)), float(m.group(3))) == (round(row["achieved_peak"], 2), lag, abs(theta))
    # the twist's unwinding: the achieved was more negative than the desired all through its last 0.2 s
    tail = (res.t >= row["window_s"][0] - 0.2) & (res.t < row["window_s"][0])
    assert np.all(res.achieved[tail, 3] < res.desired[tail, 3])
    # friction off: smaller (no dead band, a shorter lag), not gone (the loop's lag stays)
    free = run_surface_demo(_no_friction(model))
    release = (free.t >= row["window_s"][0]) & (free.t < row["window_s"][1])
    free_peak = float(np.max(np.abs(free.achieved[release, 3]))) * 1e3  # N·mm (below the report's 0.2 floor)
    assert 0.3 * row["achieved_peak"] < free_peak < 0.8 * row["achieved_peak"]
    m = re.search(r"with the motors' dry friction set to zero\s+([\d.]+)\s+N·mm", README.read_text("utf-8"))
    assert m, "README: the friction-off release sentence"
    assert float(m.group(1)) == round(free_peak, 2)
