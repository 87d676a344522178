"""Condition indicators as {name, value, unit} records (``mgs_interfaces/msg/IndicatorArray``).

``mgs_interfaces/msg/ConditionIndicators`` carries the indicators as parallel
arrays ``names[]``, ``values[]``, ``units[]``: a viewer's message path can only
index them (``values[7]``, whose meaning shifts when an indicator is added).
``IndicatorArray`` holds ``Indicator{name, value, unit}`` records instead, so a
Foxglove / Lichtblick path picks one by name::

    /mgs/monitor/indicator_array.indicators[:]{name=="vib.kurtosis"}.value

The Foxglove bridge publishes it beside every ConditionIndicators topic it serves
(``<topic>`` -> ``<namespace>/indicator_array``: :func:`indicator_array_topic`), for
a live run and for any recorded bag, old ones included; the bag keeps the
ConditionIndicators topic (the recorder, ``mgs diagnose`` and the tests read it).
"""
from __future__ import annotations

CONDITION_INDICATORS_TYPE = "mgs_interfaces/msg/ConditionIndicators"
INDICATOR_ARRAY_TYPE = "mgs_interfaces/msg/IndicatorArray"


def indicator_array_topic(indicators_topic: str) -> str:
    """The IndicatorArray topic beside a ConditionIndicators topic:
    ``/mgs/monitor/indicators`` -> ``/mgs/monitor/indicator_array``."""
    head, _, tail = indicators_topic.rpartition("/")
    return f"{head}/indicator_array" if tail == "indicators" else f"{indicators_topic}_array"


def indicator_array(msg):
    """``IndicatorArray`` of a ``ConditionIndicators`` message: the same header and
    window start, one ``Indicator`` per name (value [the unit's], unit), in the
    message's order.

    Raises
    ------
    ValueError
        ``names``, ``values`` and ``units`` differ in length (names the lengths).
    """
    from mgs_interfaces.msg import Indicator, IndicatorArray

    names, values, units = list(msg.names), list(msg.values), list(msg.units)
    if not len(names) == len(values) == len(units):
        raise ValueError(f"ConditionIndicators: names ({len(names)}), values ({len(values)}) and "
                         f"units ({len(units)}) differ in length")
    out = IndicatorArray()
    out.header = msg.header
    out.window_start = msg.window_start
    out.indicators = [Indicator(name=n, value=float(v), unit=u) for n, v, u in zip(names, values, units)]
    return out
