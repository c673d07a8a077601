"""The paper's experiments as runnable tools (row 4, beside ``device``): the bandwidth protocol
(:mod:`bandwidth`), frequency responses (:mod:`frequency`), the characterisation of real measurements
(:mod:`characterisation`), the two VR demos (:mod:`demos`) and their figures (:mod:`plots`, :mod:`demo_plots`).
Import the modules directly.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
