"""Arm tracker: IMU-to-segment calibration (AX = XB) and 7 joint angles at the IMU rate."""
