"""uavsim: multi-UAV cooperative mission simulator on JSBSim 6-DOF airframes.

Runtime package. It may import :mod:`decision`; :mod:`decision` never imports it.
"""

__version__ = "0.1.0"
