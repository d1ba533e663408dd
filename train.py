#!/usr/bin/env python3
"""Train the learners of the minimum grasp force (the card's entry point; installed as
``softgrasp-train``). ``python train.py --help`` lists the options; the body is
``experiments/train.py``."""

import sys

from softgrasp.experiments.train import main

if __name__ == "__main__":
    sys.exit(main())
