"""Recording every topic to MCAP and playing it back (the mcap library)."""
