"""The one shape-kind code of the project: the rendering kernels, the rigid bodies, the pipeline's moved objects, the
live view and the bridge's scenes all name a shape's kind by :class:`ShapeKind` (issue 22: it was coded three ways,
box 1 / sphere 2, sphere 1 / box 2 and box 0 / sphere 1)."""

from __future__ import annotations

from enum import IntEnum

from origami_haptics.errors import InputError

__all__ = ["ShapeKind", "MOVABLE"]


class ShapeKind(IntEnum):
    """A shape's kind; the integer is what the compiled kernels store (as int or as float in packed rows)."""

    PLANE = 0
    SPHERE = 1
    BOX = 2
    MESH = 3

    @property
    def label(self) -> str:
        """The lower-case name used in scene files, bridge messages and the view (``"box"``...)."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> "ShapeKind":
        """The kind named ``label`` (``"plane"``, ``"sphere"``, ``"box"``, ``"mesh"``).

        Parameters
        ----------
        label : str

        Returns
        -------
        ShapeKind

        Raises
        ------
        InputError
            For any other name.
        """
        try:
            return cls[str(label).upper()]
        except KeyError:
            raise InputError(f"shape kind must be one of {[k.label for k in cls]}, got {label!r}") from None

    @classmethod
    def of(cls, shape: object) -> "ShapeKind":
        """The kind of a shape object of :mod:`haptics.shapes` (by its class name, so this module imports none).

        Parameters
        ----------
        shape : Plane, Sphere, Box or Mesh

        Returns
        -------
        ShapeKind
        """
        return cls.from_label(type(shape).__name__)


#: The kinds that can be moved (kinematic objects of the pipeline and the bridge) and be rigid bodies.
MOVABLE = (ShapeKind.SPHERE, ShapeKind.BOX)
