"""Exceptions shared by every collab_uav package."""
from __future__ import annotations


class ConfigError(ValueError):
    """A configuration file or parameter is missing, malformed, of the wrong type or out of range.

    The message always names the file (or parameter source) and the key, so a user can fix it
    without reading code.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.source = source
        self.key = key
        self.detail = message
        where = ''
        if source is not None and key is not None:
            where = f'{source}: key {key!r}: '
        elif source is not None:
            where = f'{source}: '
        elif key is not None:
            where = f'key {key!r}: '
        super().__init__(where + message)

    @classmethod
    def from_error(cls, err: ConfigError) -> ConfigError:
        """``err`` (same file, key and message) as this subclass, e.g. a reader's own error type."""
        if isinstance(err, cls):
            return err
        return cls(err.detail, source=err.source, key=err.key)
