"""Deprecated name of ``allibot.floormap`` (the camera's floor map), kept for one release."""
