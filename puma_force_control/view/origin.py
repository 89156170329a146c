"""Who may open the view's websocket (ROS-free): the page's own origin on a loopback address, or
an origin listed in ``allowed_origins``.

A browser sends the page's ``Origin`` with every websocket handshake, so a page of another site
(or one that rebinds its DNS name to 127.0.0.1) cannot drive the controls from a visitor's
browser: its Origin is not the view's. The view's own page, served at ``http://localhost:PORT``,
``http://127.0.0.1:PORT`` or through an SSH forward (``ssh -L 8080:localhost:8080``: the browser
then says ``localhost:8080``), has an Origin equal to the Host it asked, a loopback name. A client
that sends no Origin is no browser page (a local program, which could send any header anyway):
it is let in.

``checking_origins(allowed, bind_host)`` wraps viser's server start (it has no hook of its own):
while a ViserServer is built inside it, the handshake of every websocket it serves is checked,
and a refused one gets HTTP 403 naming the Origin; and a browser may answer pings late.
"""
import contextlib
import http
import threading
from urllib.parse import urlsplit

LOOPBACK = ("localhost", "127.0.0.1", "::1")
WILDCARD = ("", "0.0.0.0", "::")
PING_TIMEOUT = 120.0   # s a browser may take to answer the server's ping


def origin_allowed(origin, host_header, allowed=(), bind_host="127.0.0.1") -> bool:
    """Whether a websocket handshake with ``Origin: origin`` to ``Host: host_header`` is let in
    (see the module docstring). ``allowed``: exact origins let in too (``http://name:port``);
    ``bind_host``: the address the view serves on, accepted as a page host when it is no
    wildcard (a view bound to one LAN address)."""
    if origin is None:
        return True
    origin = origin.strip().rstrip("/")
    if origin in {a.strip().rstrip("/") for a in allowed}:
        return True
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not host_header:
        return False
    if parts.netloc.lower() != host_header.strip().lower():   # not the page's own origin
        return False
    hosts = set(LOOPBACK)
    if bind_host not in WILDCARD:
        hosts.add(bind_host)
    return (parts.hostname or "").lower() in hosts


_patch_lock = threading.Lock()


@contextlib.contextmanager
def checking_origins(allowed=(), bind_host="127.0.0.1", refused=None):
    """Within it, a viser server started checks each websocket's Origin (``origin_allowed``);
    ``refused(origin)`` is called for each refused one (to log it)."""
    import websockets.asyncio.server as ws_server
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    original = ws_server.serve

    def check(viser_process_request):
        def process_request(connection, request):
            if request.headers.get("Upgrade", "").lower() == "websocket":
                origin = request.headers.get("Origin")
                if not origin_allowed(origin, request.headers.get("Host"), allowed, bind_host):
                    if refused is not None:
                        refused(origin)
                    return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(),
                                    f"origin {origin} is not allowed (puma_view's "
                                    "allowed_origins)\n".encode())
            return (None if viser_process_request is None
                    else viser_process_request(connection, request))
        return process_request

    def serve(*args, **kwargs):
        kwargs["process_request"] = check(kwargs.get("process_request"))
        # a browser busy drawing on a loaded machine answers pings late: with websockets'
        # default 20 s the server dropped it, and the page's "connecting" overlay then covered
        # the controls (clicks "intercepted"); a dead one is still found within PING_TIMEOUT
        kwargs.setdefault("ping_timeout", PING_TIMEOUT)
        return original(*args, **kwargs)

    with _patch_lock:
        ws_server.serve = serve
        try:
            yield
        finally:
            ws_server.serve = original
