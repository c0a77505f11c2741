"""Who a request comes from, for the per-client bounds, and whether a browser sent it from elsewhere.

A client is its remote address. Behind a reverse proxy every request comes from the proxy, so with
``NEARLIMITS_TRUST_FORWARDED_FOR`` on, the client is the last address of ``X-Forwarded-For`` (the
one the proxy itself appended; earlier entries are whatever the client wrote, so they are not
trusted). Only turn it on behind a proxy that writes that header.

Origins: a browser names the page that sent a request (``Origin``, ``Sec-Fetch-Site``); a request
from another site's page is refused for state-changing methods and for the viewer's websocket, so
a page elsewhere cannot fill the disk with uploads or drive the viewer. curl and scripts send
neither header and are unaffected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from urllib.parse import urlsplit

MAX_CLIENT_CHARS = 64


def client_id(scope: Mapping, trust_forwarded_for: bool = False) -> str:
    """The client of an ASGI scope: its remote address, or the proxy's last X-Forwarded-For entry."""
    if trust_forwarded_for:
        for name, value in scope.get("headers") or ():
            if name == b"x-forwarded-for":
                last = value.decode("latin-1").split(",")[-1].strip()
                if last:
                    return last[:MAX_CLIENT_CHARS]
    client = scope.get("client")
    return str(client[0])[:MAX_CLIENT_CHARS] if client else "unknown"


def header(scope: Mapping, name: bytes) -> str | None:
    for key, value in scope.get("headers") or ():
        if key == name:
            return value.decode("latin-1")
    return None


def host_name(host_header: str | None) -> str:
    """The host of a Host header, lower case, without its port ('[::1]:8000' -> '[::1]')."""
    host = (host_header or "").strip().lower()
    if host.startswith("["):
        return host[: host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def host_allowed(host_header: str | None, allowed: Iterable[str]) -> bool:
    names = list(allowed)
    return "*" in names or host_name(host_header) in names


def same_origin(scope: Mapping, extra_origins: Iterable[str] = ()) -> bool:
    """True unless a browser says the request comes from another site: an Origin whose host:port
    is not this request's Host (nor one of ``extra_origins``), or Sec-Fetch-Site cross-site /
    same-site. No Origin and no Sec-Fetch-Site (curl, scripts): True."""
    origin = header(scope, b"origin")
    fetch_site = (header(scope, b"sec-fetch-site") or "").lower()
    if origin is None:
        return fetch_site not in ("cross-site", "same-site")
    if origin == "null":  # a sandboxed frame or a local file
        return False
    if origin.rstrip("/").lower() in set(extra_origins):
        return True
    parts = urlsplit(origin)
    return bool(parts.netloc) and parts.netloc.lower() == (header(scope, b"host") or "").strip().lower()
