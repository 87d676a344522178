"""Bring-up: the twin and the user's nodes from one YAML file (``mgs up``, the fixture).

:mod:`mgs_twin.bringup.config` reads the file (no ROS imported);
:mod:`mgs_twin.bringup.up` starts, watches and tears down.
"""
from .config import Bringup, BringupError, NodeSpec, load_bringup

__all__ = ["Bringup", "BringupError", "NodeSpec", "load_bringup"]
