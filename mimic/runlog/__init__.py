"""The run log: every mimic command logs to rerun (.rrd) and MCAP together, plus a JSON manifest."""
