"""The GripForce experiment: its settings, trainer-evaluator and figures."""
