"""``python -m skinlod``: the ``skinlod`` command (its child process reports a death by a signal)."""
import sys

from skinlod._entry import main

sys.exit(main())
