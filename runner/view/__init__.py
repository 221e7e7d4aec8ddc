"""Looking at runs and diagrams.

- ``plot``: figures of signals and expressions over them (``legcosim plot``), and of a
  comparison's differences;
- ``compare``: two runs compared signal by signal, and the summary;
- ``columns``: which port a trace column belongs to, the columns a list of signals
  selects, where a run that did not finish stopped (what plot and compare share);
- ``show``: ``legcosim show`` and ``draw``; ``layout``: the drawing's layered layout.

May import: ``core``, ``loader``.
"""
