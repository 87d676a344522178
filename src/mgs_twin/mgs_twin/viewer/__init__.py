"""Live view of the twin over the Foxglove WebSocket protocol (``--foxglove [PORT]``).

:class:`~mgs_twin.viewer.bridge.FoxgloveBridge` serves the ROS graph's topics
(of ``mgs run``, ``mgs live`` or ``mgs replay``) to Foxglove / Lichtblick as CDR
with their ``ros2msg`` schemas, through ``foxglove-sdk`` (PyPI); the shipped
layout is ``docs/foxglove/layout.json``.  :mod:`.indicators` turns the monitor's
parallel arrays into {name, value, unit} records a message path can select.
"""
from .indicators import INDICATOR_ARRAY_TYPE, indicator_array, indicator_array_topic

__all__ = ["INDICATOR_ARRAY_TYPE", "indicator_array", "indicator_array_topic"]
