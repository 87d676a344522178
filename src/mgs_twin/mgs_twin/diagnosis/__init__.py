"""The diagnosis of the twin's own recordings against the twin's own healthy prediction.

* :mod:`.reference` — :class:`~.reference.TwinReference`: the batch twin run
  healthy at a measured operating point over a few noise seeds, the spread
  of its windows, what it covers; a local crack calibration at that point;
  :class:`~.reference.ReferenceSet`, the monitor's reference source.
* :mod:`.twin_bag` — ``mgs diagnose BAG`` for a bag the twin recorded: the
  steady operating points as the monitor measures them, a reference at each,
  every window scored against the one that covers it, the report.
"""
from .reference import (ReferenceSet, ReferenceSettings, TwinContext, TwinReference, build_twin_reference,
                        estimate_crack)

__all__ = ["ReferenceSet", "ReferenceSettings", "TwinContext", "TwinReference", "build_twin_reference",
           "estimate_crack"]
