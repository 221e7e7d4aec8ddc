"""``python -m legcosim.runner.cli``: the ``legcosim`` command."""
import sys

from .commands import main

sys.exit(main())
