"""Every number of the paper that the reproduction compares against, in one place (paper units: mm, °, N, N·mm,
Hz, s). Sources are the paper's sections, tables and figure captions (docs/device-facts.md §5 and §6 list them).

Only this module holds the paper's figures. Lower layers cannot import it (it sits above them): where they draw a
reference they take it as an argument (``BandwidthResult.plot(paper_cutoff_hz)``,
``sensitivity_study(paper_cutoff_hz=...)``), and the comparisons are made in this package. The paper's experimental
INPUTS are the defaults of the code that runs them and are not copied here: the bandwidth protocol
(``experiments.bandwidth.PAPER_FREQUENCIES``, :class:`~origami_haptics.experiments.bandwidth.BandwidthProtocol`'s
2 mm / 14° amplitudes and 3 sweeps) and the VR demos' block (500 N/m, friction 2.0 / 1.8, in
:mod:`experiments.demos`). Table I stays here although the default model holds the same dimensions: the
reproduction shows the loaded model's values beside the paper's.
"""

from __future__ import annotations

__all__ = ["TABLE_I", "SPECIFICATION", "TABLE_II", "BANDWIDTH", "WORKSPACE", "FIG6", "FIG7"]

#: Paper Table I: dimensions and components, (value, unit).
TABLE_I = {
    "L": (17.5, "mm"), "l": (15.0, "mm"), "d": (7.5, "mm"), "h": (17.5, "mm"), "d1": (12.15, "mm"),
    "h1": (4.97, "mm"), "gear ratio": (57.0, "-"), "encoder counts per motor turn": (512.0, "counts"),
    "loop rate": (1900.0, "Hz"),  # §II-A
    "size": ((80.0, 80.0, 45.0), "mm"), "mass": (50.0, "g"),
}

#: Paper Table I / abstract: the specification (maximum forces the design aims at).
SPECIFICATION = {"shear": (1.5, "N"), "normal": (2.0, "N"), "torque": (5.0, "N·mm")}

#: Paper Table II: measured maximum forces, mean and standard deviation over 4 repetitions (ATI Nano-17).
TABLE_II = {
    "+x": (1.05, 0.09, "N"),
    "-x": (1.06, 0.05, "N"),
    "+y": (1.25, 0.08, "N"),
    "-y": (1.61, 0.08, "N"),
    "+z": (1.39, 0.13, "N"),
    "theta+": (5.6, 1.4, "N·mm"),
    "theta-": (-8.2, 0.8, "N·mm"),
}

#: Paper §IV-A and Fig. 4: the bandwidth result (the protocol is experiments.bandwidth's default).
BANDWIDTH = {"overall_cutoff_hz": 9.0, "limiting_dof": "z"}

#: Paper §IV-B, Fig. 5 and abstract: workspace.
WORKSPACE = {
    "free_text_mm_deg": {"x": 13.0, "y": 12.0, "z": 9.0, "theta": 30.0},  # ± extents, text
    "free_caption_mm_deg": {"x": 24.0, "y": 26.0, "z": 18.0, "theta": 30.0},  # ± extents, Fig. 5 caption
    "rotation_cube_mm": (8.0, 10.0, 8.0), "rotation_cube_cm3": 0.64, "rotation_total_deg": 60.0,
}

#: Paper Fig. 6 caption (surface demo): phases [s] and what each shows.
FIG6 = {
    "shear": {"window_s": (1.0, 4.0), "what": "shear while the finger slides back and forth, mostly along y"},
    "torsion": {"window_s": (6.0, 10.0), "what": "torsion while the finger twists clockwise then counter-clockwise"},
}

#: Paper Fig. 7 caption (pick and release): contact at about 2 s; the block turns in the grasp (torsion); during
#: the hold a constant normal force, shear toward −y and a twist until release.
FIG7 = {
    "contact_s": 2.0,
    "hold": {"normal": "constant", "shear_y_sign": -1, "twist": "present until release"},
}
