"""``python -m agents.sweep``: the Ray Tune sweep (:func:`agents.sweep.tune.main`)."""

import sys

from agents.sweep.tune import main

if __name__ == "__main__":
    sys.exit(main())
