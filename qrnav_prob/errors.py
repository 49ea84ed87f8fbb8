"""One error type for every bad input, rendered as a single line."""

from __future__ import annotations


class QrnavError(ValueError):
    """Bad input: a map, a config, a message or an argument.

    ``where`` names the place (file, key path, topic) and ``what`` says what is
    wrong; ``str()`` is one line suitable for a CLI or a ROS warning.
    """

    def __init__(self, where: str, what: str):
        self.where = where
        self.what = what
        super().__init__(f"{where}: {what}" if where else what)


class MapError(QrnavError):
    """A map file that cannot be used; refused at load."""


class ConfigError(QrnavError):
    """A configuration file or parameter that cannot be used."""


class InputError(QrnavError):
    """A measurement (odometry, sighting, image) refused before it reaches the belief."""
