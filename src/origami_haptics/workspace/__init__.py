"""Workspace and force capability of the device over the 4-D pose space (x, y, z [m], θ [rad]).

Row 3 of the layers (beside ``sim``): imports ``mechanism``, ``model`` and ``_util``. Modules: :mod:`.grid` (the
pose grid, constraints, rotation requirement), :mod:`.poses` (per-pose tests and forces), :mod:`.boxes` (largest
boxes and their off-grid check), :mod:`.analysis` (the grid analysis; re-exports every public name),
:mod:`.convergence` (coarse-to-fine box search, grid convergence) and :mod:`.plots` (figures). Import them directly.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
