"""User studies with the device (``ohd study``, docs/study.md): which DoFs matter.

A study file (:mod:`spec`) names conditions as DoF masks of the rendered wrench, a task (discrimination with QUEST+
or constant stimuli, :mod:`discrimination`; the pick-and-place of the paper's second demo, :mod:`manipulation`),
the design (:mod:`schedule`: Williams / Latin-square counterbalancing, practice, breaks) and the participant's
limits. :mod:`run` runs a session on the one haptic pipeline (simulated device, simulated time) into a BIDS-like
folder and resumes it; :mod:`observer` is the simulated participant, :mod:`page` the real participant's page;
:mod:`analysis` fits psychometric functions (psignifit) and tests conditions (pingouin), :mod:`plots` and
:mod:`report` show them.
"""

__all__: list[str] = []
