"""The condition monitor's ROS side: feeding it, references, the report."""
