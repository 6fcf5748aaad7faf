"""rosbag2-compatible MCAP bags: write (the recorder), read back (also bags cut short)."""
