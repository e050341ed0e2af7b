"""``python -m smartshapes`` is the same as the ``smartshapes`` command."""

import sys

from smartshapes.cli import main

if __name__ == "__main__":
    sys.exit(main())
