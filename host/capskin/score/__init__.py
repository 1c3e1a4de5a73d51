"""The scorer: methods, metrics and the table of `capskin score`."""
