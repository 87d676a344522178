"""ROS-native configuration (issue 13): ``--ros-args`` for every ``mgs`` command, standard
rcl parameter files, and the models' parameters declared on the twin's nodes.

:mod:`.args` parses ``--ros-args`` (no ROS imported); :mod:`.files` reads rcl
parameter files (``/**`` and node names) into the participants' overrides;
:mod:`.declare` declares a model's parameter dataclass as read-only ROS
parameters with descriptors (unit, range, source).
"""
from .args import RosArgs, RosArgsError, node_parameters, split_ros_args

__all__ = ["RosArgs", "RosArgsError", "node_parameters", "split_ros_args"]
