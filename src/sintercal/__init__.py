"""sintercal: calibrate a thermo-mechanical DEM model of laser sintering of polymer particle pairs.

Layers (lower never imports higher): ``config`` -> ``optics`` -> ``engine`` -> ``calibration``
-> ``io``/``report`` -> ``cli``/``workflow``.
"""

__version__ = "0.1.0"
