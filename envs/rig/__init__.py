"""The two-palm rig's procedures: grasp trial, probes, iterative lifting (the oracle), shake, grip
sensing."""
