"""``python -m allibot.report``: figures and ``report.md`` from finished optimizations."""
