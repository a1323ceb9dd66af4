"""``python -m skinlod.cli``: the same as the ``skinlod`` command."""
import sys

from skinlod.cli import main

sys.exit(main())
