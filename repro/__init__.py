"""The thesis' experiment set (Chapter 4) as commands: ``legcosim reproduce``."""
