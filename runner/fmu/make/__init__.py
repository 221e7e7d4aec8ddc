"""FMUs built from C sources (``fmus/``, a test FMU's folder, or a user's).

- ``build``: compiling and zipping an FMU, its model description (FMI 2.0 and 3.0), and
  ``load_table``, a folder's variable table;
- ``gen``: the variable table generated from a Python block's ``Param``/``Port``
  declarations and ``fmu.yaml``;
- ``table``: the variable table checked and normalised, and the instantiation token;
- ``own``: a hand-written FMU (its own model description and FMI functions);
- ``units``: FMI unit definitions from the blocks' unit strings.

May import what :mod:`legcosim.runner.fmu` may.
"""
