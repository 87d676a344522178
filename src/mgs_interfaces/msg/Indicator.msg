# One condition indicator: its name, value and unit, so that a viewer's message path
# can pick it by name (Foxglove: indicators[:]{name=="vib.kurtosis"}.value).
string name                 # e.g. vib.kurtosis, cur.sb_lower1_db
float64 value               # in `unit`; NaN when not evaluated
string unit                 # "1", "dB", "m/s^2", ...
