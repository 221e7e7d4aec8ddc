"""The runner as a library.

- ``library``: load, run and store a diagram, as the CLI does (and users' scripts may);
- ``python``: the Python API behind ``legcosim.run``, ``load``, ``read``, ``compare`` and
  ``sweep``.

May import every part of the runner but ``cli``.
"""
