"""Train an SB3 agent on Alkylation-v1: ``python train.py --algo sac --scenario load --seed 0``.

All the work is in :mod:`agents.cli` and :mod:`agents.online.training`; ``python train.py --help`` lists the options.
"""

import sys

from agents.cli import main

if __name__ == "__main__":
    sys.exit(main())
