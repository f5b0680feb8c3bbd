"""The bottom layer: errors and exit codes, log routing, core counts, the clock, terminal lines."""
