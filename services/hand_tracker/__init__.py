"""Hand tracker: sEMG → gesture (ELM) and desired grasp force (compensated log regression, TCN)."""
