"""``python -m wired.sim``: run the simulated cell (see ``wired.sim.cli``)."""

from __future__ import annotations

import sys

from wired.sim.cli import main

if __name__ == "__main__":
    sys.exit(main())
