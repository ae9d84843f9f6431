"""The synthetic world: a scripted operator (scenario, arm motion, sEMG and IMU models), pure.

Any layer may use it: acquisition streams it, the robot places its objects where the scenario's
reach postures put the hand, the hand tracker trains on its cued sessions, and the evaluation and
benchmark commands replay it offline. It never touches the bus. Scenarios ship with the package
(`common/world/scenarios/`); users add their own on a search path (see `scenario.py`).
"""
