"""A test rig's recordings: import (``mgs bag import``), healthy references
(``mgs baseline learn``) and the diagnosis of a rig bag (``mgs diagnose --rig``).

Modules
-------
importer   DAQ files (CSV / gzip'd CSV, WAV, MATLAB .mat) -> an ordinary bag of the rig's topics
recording  a rig bag read back into arrays (stamps checked against the sample rate)
analysis   windows of whole reference-shaft revolutions in the order domain -> indicators
reference  the healthy reference learned from a rig's own recordings, and the diagnosis against it

The rig's description (gearbox, speed source, channels, recording format) is
:mod:`mgs_twin.rig.config`.
"""
