"""Parameter studies over whole diagrams: failure thresholds and sweeps.

- ``probe``: one run of a study (status, failure time, metrics) and the worker pools;
- ``bracket``: threshold searches (``threshold``, and several at once sharing a pool);
- ``sweep``: a grid of parameter sets, locally or on a Dask cluster.

May import: ``core``, ``engine``, ``loader``, ``fmu``.
"""
