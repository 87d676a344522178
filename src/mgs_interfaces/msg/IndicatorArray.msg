# The condition indicators of one analysis window as {name, value, unit} records
# (monitor -> viewers; the same numbers as ConditionIndicators' parallel arrays).
# header.stamp: simulated time of the window's end.
std_msgs/Header header
builtin_interfaces/Time window_start
Indicator[] indicators
