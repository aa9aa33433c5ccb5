"""``natnet://HOST[:PORT]?body=NAME[&up=y|z]`` (PORT: Motive's command port, default 1510)."""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

DEFAULT_NATNET_PORT = 1510


@dataclass(frozen=True)
class MocapUrl:
    scheme: str
    host: str
    port: int
    body: str | None      # rigid-body name (or its numeric id as text); None: the only / first body
    up: str = "y"         # Motive's up axis: "y" (its default) or "z"


def parse_mocap_url(url: str) -> MocapUrl:
    """Parse a mocap URL; ValueError with the reason on anything else."""
    parts = urlsplit(url)
    if parts.scheme != "natnet":
        raise ValueError(f"unsupported mocap URL {url!r}: expected natnet://HOST[:PORT]?body=NAME")
    if not parts.hostname:
        raise ValueError(f"mocap URL {url!r} has no host")
    try:
        port = parts.port or DEFAULT_NATNET_PORT
    except ValueError as exc:
        raise ValueError(f"mocap URL {url!r}: bad port ({exc})") from None
    query = parse_qs(parts.query, keep_blank_values=True)
    unknown = set(query) - {"body", "up"}
    if unknown:
        raise ValueError(f"mocap URL {url!r}: unknown option(s) {', '.join(sorted(unknown))} (known: body, up)")
    body = query.get("body", [None])[-1] or None
    up = query.get("up", ["y"])[-1].lower()
    if up not in ("y", "z"):
        raise ValueError(f"mocap URL {url!r}: up must be y or z (got {up!r})")
    return MocapUrl("natnet", parts.hostname, port, body, up)
