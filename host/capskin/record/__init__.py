"""Recording and reading back: MCAP writer and reader, CSV reader."""
