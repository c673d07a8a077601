"""The ``ohd`` command line (:mod:`origami_haptics.cli.main`), one module per command group.

Nothing is public here: the entry point is :func:`origami_haptics.cli.main.main`.
"""

__all__: list[str] = []
