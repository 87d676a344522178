"""The lock-step protocol: participants, coordinator, schedule, processes and domains."""
