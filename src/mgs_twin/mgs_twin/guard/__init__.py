"""Runs under faults: what keeps bad input, dead coordinators and shared domains
from turning into tracebacks, hangs, orphans or crossed recordings (issue 14,
items 7-10; docs/design.md, "Runs under faults").

``inputs``       reading a user's files and YAML (binary, folders, alias bombs, YAML 1.1
                 numbers), bounded reprs in error texts, domain ids
``domain_lock``  one run per ROS domain on a machine, naming the holder
``parent``       participants that end when their coordinator is gone
``step_bound``   the longest exchange step the speed loop tolerates
"""
