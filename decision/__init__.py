"""Pure decision layer: threats, sparse A* planning, satisficing allocation, ETA coordination.

Imports nothing from :mod:`uavsim` and never JSBSim; it sees the world as plain data
(ENU metres, seconds, radians, kilograms).
"""
