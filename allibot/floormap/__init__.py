"""``python -m allibot.floormap``: the overhead camera's pixel-to-floor map, for ``backend=robot``."""
