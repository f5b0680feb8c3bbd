"""The backend seam: MuJoCo (and later PyBullet and the real robot) implement ``Backend``."""

from allibot.backends.base import Backend, ControlCommand, Observation

__all__ = ["Backend", "ControlCommand", "Observation"]
