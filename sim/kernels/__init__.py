"""Compiled (numba) loops of the simulator's hot path and of the visibility build.

Each module holds the kernels of one caller (``navigator`` for ``sim.crowd``, ``route`` for the
per-step shortest-path query of ``sim.blockvis``, ``visibility`` for ``sim.visibility``'s trace);
they take and return numpy arrays and know nothing about tensors. Compiled with ``cache=True``,
so a process after the first loads them from ``__pycache__`` instead of compiling.
"""
