"""Result objects give their numbers as JSON-ready dicts in the paper's units (compute apart from display)."""

import json

import numpy as np
import pytest

import origami_haptics as oh
from origami_haptics.sim.closed_loop import step_response


def test_force_capability_to_dict_is_the_rows_in_paper_units(model):
    cap = oh.force_capability(model, model.limits.neutral_pose)
    d = json.loads(json.dumps(cap.to_dict()))
    row = cap.row("combined")
    assert d["combined"]["F+x"] == row["F+x"]
    assert d["combined"]["Mz+"] == row["Mz+"] * 1e3  # N·m → N·mm
    assert d["pose_mm_deg"][2] == model.limits.neutral_pose[2] * 1e3


def test_closed_loop_to_dict_summarises_the_run(model):
    run, target = step_response(model, [0, 0, 0.001, 0], duration=0.05)
    d = json.loads(json.dumps(run.to_dict()))
    assert d["ticks"] == run.t.size and d["completed"]
    assert np.isclose(d["max_current_mA"], np.max(np.abs(run.current)) * 1e3)
    assert np.allclose(d["final_pose_mm_deg"][:3], run.pose[-1, :3] * 1e3)


def test_workspace_to_dict_is_its_summary(model):
    from origami_haptics.workspace import analysis as ws

    res = ws.analyse_workspace(model, ws.GridSpec.from_steps(4.0, 10.0))
    assert json.loads(json.dumps(res.to_dict())) == json.loads(json.dumps(res.summary()))


def test_workspace_result_plots_and_saves_its_figures(model, tmp_path):
    """The result's own .plot() / .save_figures(): figures, not pyplot state; the PNGs are real images."""
    from matplotlib.figure import Figure

    from origami_haptics.workspace import analysis as ws

    res = ws.analyse_workspace(model, ws.GridSpec.from_steps(4.0, 10.0))
    figs = res.plot()
    assert set(figs) == {"workspace_3d", "workspace_slice", "force_maps"}
    assert all(isinstance(f, Figure) and f.axes for f in figs.values())
    paths = res.save_figures(tmp_path / "ws")
    assert sorted(p.name for p in paths) == ["force_maps.png", "workspace_3d.png", "workspace_slice.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000 for p in paths)


def test_force_map_result_indexes_x_then_y_and_converts_to_paper_units(model):
    """ForceMap: entry [i, j] is the capability at (x_i, y_j) (checked at an off-axis point, where x and y differ),
    unreachable poses are NaN (None in JSON), Mz+ is N·mm in to_dict, bad arguments are refused by name."""
    from origami_haptics.errors import InputError
    from origami_haptics.mechanism.statics import force_capability
    from origami_haptics.workspace.force_map import ForceMap, force_map

    z = model.limits.neutral_pose[2]
    fm = force_map(model, z, half_extent=0.02, n=5)
    assert isinstance(fm, ForceMap)
    i, j = 3, 2  # x = +10 mm, y = 0 (F+x there differs from F+x at x = 0, y = +10 mm)
    assert np.isfinite(fm.maps["F+x"][i, j])
    want = force_capability(model, np.array([fm.x[i], fm.y[j], z, 0.0]), friction=True).row("combined")
    assert fm.maps["F+x"][i, j] == want["F+x"] and fm.maps["Mz+"][i, j] == want["Mz+"]
    assert abs(fm.maps["F+x"][i, j] - fm.maps["F+x"][j, i]) > 0.1  # so [i, j] vs [j, i] is told apart
    assert np.isnan(fm.maps["F+z"][0, 0])  # (−20, −20) mm is out of reach
    d = json.loads(json.dumps(fm.to_dict()))
    assert d["maps"]["F+z"][0][0] is None and d["units"]["Mz+"] == "N·mm"
    ok = np.isfinite(fm.maps["Mz+"])
    assert d["range"]["Mz+"]["max"] == pytest.approx(np.max(fm.maps["Mz+"][ok]) * 1e3)
    fig = fm.plot()
    assert len(fig.axes) == 8  # four panels, four colour bars
    for bad in ({"n": 1}, {"half_extent": 0.0}, {"theta": float("nan")}):
        with pytest.raises(InputError):
            force_map(model, z, **bad)

