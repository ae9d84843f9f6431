"""Robot: a MuJoCo K-Arm (7 DOF, from its DH table) with a 16-DOF four-finger hand, at 1 kHz."""
