"""spidercal — bring up, calibrate and walk a four-legged, twelve-servo spider robot.

The library core never prints; :mod:`spidercal.cli` is the only part that talks
to the terminal. Units inside: centimetres and radians.
"""

__version__ = "0.1.0"
