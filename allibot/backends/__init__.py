"""The backend seam: MuJoCo, PyBullet and the real robot implement ``Backend``; ``backend_from_config``
builds the one a config names."""

from allibot.backends.base import Backend
from allibot.backends.factory import backend_from_config

__all__ = ["Backend", "backend_from_config"]
