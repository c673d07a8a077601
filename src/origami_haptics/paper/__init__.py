"""The paper's numbers (:mod:`~origami_haptics.paper.numbers`) and their reproduction from the model
(:mod:`~origami_haptics.paper.reproduce`, :mod:`~origami_haptics.paper.demo_compare`, :mod:`~origami_haptics.paper.html`).

Nothing is public here: import from the modules.
"""

__all__: list[str] = []
