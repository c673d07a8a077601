"""paper/numbers.py is the only home of the paper's figures: lower layers hold none (they take a reference as an
argument), and every comparison's paper column is read from it."""

import math

import numpy as np

from origami_haptics.paper import numbers as N


def test_lower_layers_hold_no_copy_of_the_papers_results():
    """Regression: the 9 Hz cut-off, the workspace half-ranges and the cube lived in experiments and workspace."""
    from origami_haptics.experiments import bandwidth, plots
    from origami_haptics.workspace import analysis, grid

    assert not hasattr(bandwidth, "PAPER_BANDWIDTH")
    assert not hasattr(grid, "PAPER") and not hasattr(analysis, "PAPER") and not hasattr(analysis, "paper_comparison")
    import inspect

    assert inspect.signature(plots.plot_bode).parameters["paper_cutoff_hz"].default is None
    assert math.isnan(inspect.signature(bandwidth.sensitivity_study).parameters["paper_cutoff_hz"].default)


def test_workspace_comparison_reads_the_paper_from_numbers(model):
    from origami_haptics.paper.workspace_compare import paper_comparison
    from origami_haptics.workspace import analysis as ws

    res = ws.analyse_workspace(model, ws.GridSpec.from_steps(4.0, 10.0))
    rows = {r["quantity"]: r for r in paper_comparison(res)}
    for a in ("x", "y", "z", "theta"):
        assert rows[f"{a} half-range, whole workspace"]["paper"] == N.WORKSPACE["free_text_mm_deg"][a]
    if res.box is not None:
        sides = [rows[q]["paper"] for q in rows if q.startswith("largest box, ") and "side" in q]
        assert tuple(sides) == N.WORKSPACE["rotation_cube_mm"]
        assert rows["largest box, volume"]["paper"] == N.WORKSPACE["rotation_cube_cm3"]
    for r in rows.values():
        assert r["difference"] == r["model"] - r["paper"]


def test_bode_draws_a_reference_line_only_when_given_one():
    from origami_haptics.experiments.frequency import BandwidthResult
    from origami_haptics.experiments.plots import plot_bode

    f = np.array([0.1, 1.0, 10.0])
    mag = np.zeros((4, 3))
    res = BandwidthResult(frequencies=f, magnitude_db=mag, phase_deg=mag.copy(), gain_sweeps=np.ones((4, 1, 3)),
                          phase_sweeps=np.zeros((4, 1, 3)), cutoff_hz=np.full(4, np.inf))

    def vertical_lines(fig):
        ax = fig.axes[0]
        return [ln for ln in ax.get_lines() if len(set(ln.get_xdata())) == 1]

    assert not any(9.0 in ln.get_xdata() for ln in vertical_lines(plot_bode(res)))
    ref = N.BANDWIDTH["overall_cutoff_hz"]
    assert any(ref in ln.get_xdata() for ln in vertical_lines(res.plot(ref)))
