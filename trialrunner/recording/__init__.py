"""Recording: the recorder interface, MCAP writer, journal, readers."""
