"""Configuration: schemas (ConfigStore), composition and validation."""

from allibot.config.compose import CONF_DIR, compose_config, load_config
from allibot.config.validate import validate
from allibot.core.errors import ConfigError

__all__ = ["CONF_DIR", "ConfigError", "compose_config", "load_config", "validate"]
