"""Models of the board's sensors: what the real hardware would put on the wire."""
