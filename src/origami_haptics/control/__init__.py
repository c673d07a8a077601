"""The haptic pipeline and its parts: the one control tick (:mod:`haptic`), its contract's types (:mod:`tick`),
the rendered finger side (:mod:`fingers`), the pose / wrench command path (:mod:`pipeline`), the discrete PID
(:mod:`pid`) and the safety supervisor (:mod:`safety`). Import the modules directly.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
