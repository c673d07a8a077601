"""The simulated device: actuators, plant, closed-loop runs, and the simulated backend of the haptic pipeline.

``simulated_pipeline`` and ``SimulatedBackend`` are loaded on first use (the package stays light to import)."""

__all__ = ["SimulatedBackend", "simulated_pipeline"]


def __getattr__(name: str):  # noqa: ANN202 - PEP 562 lazy attribute
    if name in __all__:
        from origami_haptics.sim import backend

        return getattr(backend, name)
    raise AttributeError(f"module 'origami_haptics.sim' has no attribute {name!r}")
