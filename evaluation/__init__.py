"""Scoring, reports and experiment settings: everything around the learners, none of them."""
