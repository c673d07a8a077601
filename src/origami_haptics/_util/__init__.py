"""Private utilities of the package: argument checks, the one jit decorator, figure helpers, vendor-library loading.

Nothing here is public API; every other subpackage may import it (it sits below them all but ``errors``).
"""

__all__: list[str] = []
