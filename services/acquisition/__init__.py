"""Acquisition: the only source of sensor data (synthetic operator, dataset/MCAP replay, LSL)."""
