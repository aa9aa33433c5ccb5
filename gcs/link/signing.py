"""The ground station's signing key for this run (``gcs fly|trial --signing-key FILE``).

:func:`use_key_file` checks the file (64 hex characters; :class:`quadcommon.configfile.ConfigError`
naming the file and the reason → exit 2) and records its path in the environment variable
:data:`ENV_KEY_FILE`, so trial worker processes and the bundled sim's command line see the same key;
:class:`gcs.link.connection.GcsLink` signs with :func:`session_key` unless given a key.
"""

from __future__ import annotations

import os

from mavwire.signing import SigningKeyError, load_key

ENV_KEY_FILE = "GCS_SIGNING_KEY_FILE"
_cache: dict[str, bytes] = {}


def use_key_file(path: str | None) -> bytes | None:
    """Check and adopt ``path`` as this process's (and its children's) signing key; None: unsigned."""
    from quadcommon.configfile import ConfigError

    if path is None:
        os.environ.pop(ENV_KEY_FILE, None)
        return None
    try:
        key = load_key(path)
    except SigningKeyError as exc:
        raise ConfigError(exc.file, None, f"--signing-key: {exc.reason}") from None
    path = os.path.abspath(path)
    _cache[path] = key
    os.environ[ENV_KEY_FILE] = path
    return key


def session_key_file() -> str | None:
    return os.environ.get(ENV_KEY_FILE) or None


def session_key() -> bytes | None:
    """The key adopted with :func:`use_key_file` (here or in a parent process), else None."""
    path = session_key_file()
    if path is None:
        return None
    key = _cache.get(path)
    if key is None:
        key = _cache[path] = load_key(path)
    return key


__all__ = ["use_key_file", "session_key", "session_key_file", "ENV_KEY_FILE"]
