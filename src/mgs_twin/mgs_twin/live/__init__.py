"""The twin beside a rig: the live bridge and its command."""
