"""The live 3-D view in the browser (row 4, beside ``experiments`` and ``device``): the scene, the finger and its
proxy, the rendered and achieved wrench, the device, loop statistics; the interactive demos on the simulated device.

Submodules: ``channel`` (the bounded loop → view channel), ``guard`` (sanitising page input), ``spec`` (what to
draw), ``server`` (the viser scene graph, loopback only), ``proxy`` (the token-checking reverse proxy that puts the
page on another address), ``process`` (the view in its own process), ``session`` (the interactive haptic loop),
``replay`` (a run log with a time slider). Import them directly; this package imports
nothing heavy.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
