"""Collision checks without physics (python-fcl): the open hand against object and table
(`checker`), the closing sweep, the hand's shapes and their kinematics."""
