"""Train an SB3 agent on Alkylation-v1: ``python train.py --algo sac --scenario load --seed 0``.

All the work is in :mod:`agents.cli` and :mod:`agents.online.training`; ``python train.py --help`` lists the options.
"""

import sys

try:
    from agents.cli import main
except KeyboardInterrupt:  # Ctrl-C while the modules load: one line, not a traceback
    print("train.py: interrupted while starting: nothing was written", file=sys.stderr)
    sys.exit(130)

if __name__ == "__main__":
    sys.exit(main())
