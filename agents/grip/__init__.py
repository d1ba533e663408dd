"""Grip-force controllers for GripForce: the reflex, the table's schedule, the SB3 residual."""
