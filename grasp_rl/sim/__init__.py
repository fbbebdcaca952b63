"""The MuJoCo side: the tabletop scene, the grasp executor (place, close, lift), contacts and
the hold test against gravity."""
