"""A physics simulator of the robot (MuJoCo): the model, and a backend that walks it.

- :func:`~.model.mjcf` — the robot a profile describes as an MJCF model
  (REP-103, metres; joint positions are θ of eq. (2.1)); ``spidercal sim export``.
- :class:`~.backend.SimBackend` — ``--backend sim``: the pulses a command sends
  drive simulated servos on a simulated robot standing on a floor, and
  :meth:`~.backend.SimBackend.report` says how it went (tilt, foot slip, body
  contact, where it ended up): :class:`~.backend.SimReport`.

MuJoCo is an optional dependency (``pip install 'spidercal[sim]'``), imported
only when a simulation starts; writing the model needs nothing but numpy.
"""

from __future__ import annotations

from .backend import SimBackend, SimReport
from .model import from_ros, mjcf, to_ros

__all__ = ["SimBackend", "SimReport", "from_ros", "mjcf", "to_ros"]
