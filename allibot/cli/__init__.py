"""The command line ``python -m allibot`` and the modes it dispatches to."""
