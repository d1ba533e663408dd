"""The learners: the learning table, the supervised regressor, the SB3 regressor (sb3) and
the grip controllers (grip)."""
