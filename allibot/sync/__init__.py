"""``python -m allibot.sync``: push what an MLflow store misses of the records."""
