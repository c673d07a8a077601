"""paper/numbers.py holds every paper number; the copies lower layers need as defaults must equal it."""

from origami_haptics.experiments.bandwidth import PAPER_BANDWIDTH, PAPER_FREQUENCIES, BandwidthProtocol
from origami_haptics.paper import numbers as N
from origami_haptics.paper.reproduce import PAPER_FORCES
from origami_haptics.workspace.analysis import PAPER


def test_lower_layer_copies_equal_the_paper_numbers():
    assert PAPER_FREQUENCIES == N.BANDWIDTH["frequencies_hz"]
    assert PAPER_BANDWIDTH == {"overall_cutoff_hz": N.BANDWIDTH["overall_cutoff_hz"], "limiting_dof": N.BANDWIDTH["limiting_dof"]}
    proto = BandwidthProtocol()
    assert proto.sweeps == N.BANDWIDTH["sweeps"]
    assert proto.amplitudes[:3] == (N.BANDWIDTH["amplitude_mm"] / 1e3,) * 3
    assert abs(proto.amplitudes[3] - N.BANDWIDTH["amplitude_deg"] * 3.141592653589793 / 180) < 1e-15
    assert PAPER["half_range_mm_deg"] == N.WORKSPACE["free_text_mm_deg"]
    assert PAPER["cube_volume_cm3"] == N.WORKSPACE["rotation_cube_cm3"]
    assert tuple(PAPER["cube_mm"].values()) == N.WORKSPACE["rotation_cube_mm"]
    assert PAPER["spec_forces"] == {"shear_N": N.SPECIFICATION["shear"][0], "normal_N": N.SPECIFICATION["normal"][0],
                                    "torque_Nmm": N.SPECIFICATION["torque"][0]}
    assert PAPER_FORCES is N.TABLE_II
