"""Messages on the wire: the CDR codec and the one mapping between messages and values."""
