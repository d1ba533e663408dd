#!/usr/bin/env python3
"""Evaluate a training run on unseen objects (the card's entry point; installed as
``softgrasp-evaluate``). ``python evaluate.py --help`` lists the options; the body is
``experiments/evaluate.py``."""

import sys

from softgrasp.experiments.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
