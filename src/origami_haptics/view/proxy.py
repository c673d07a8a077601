"""Network exposure of the view behind a shared token: an authenticating reverse proxy in front of viser.

viser (1.1) has no authentication: its server answers every HTTP request with the client's files and accepts every
WebSocket, and the WebSocket can move the virtual finger. So viser always binds 127.0.0.1, and a page on another
address goes through :class:`AuthProxy`, which binds the public address and forwards to viser only what carries the
token:

- an HTTP request (the page and its assets) with ``?token=TOKEN`` in its query or the ``ohd_view_token`` cookie; a
  page fetched with the query gets the cookie (HttpOnly, SameSite=Strict), so its assets and its WebSocket, which
  the client opens without the query, carry it;
- a WebSocket upgrade with the same cookie or query, from no other origin than the page's own (a page of another
  site cannot open it with the browser's cookie: SameSite=Strict, and the Origin check besides).

Everything else gets 401 (no or a wrong token) or 403 (a foreign origin) and is counted; tokens are compared with
:func:`hmac.compare_digest`. HTTP parsing and its limits are websockets' (a project dependency); the proxy adds no
package. The token travels in clear text (plain HTTP): it keeps out whoever reaches the port, not an eavesdropper on
the network.
"""

from __future__ import annotations

import asyncio
import hmac
import http
import http.client
import http.cookies
import re
import secrets
import threading
from urllib.parse import parse_qs, urlsplit

from origami_haptics.errors import InputError, ViewError

__all__ = ["AuthProxy", "serve_view", "check_token", "new_token", "COOKIE", "TOKEN_MIN", "reachable_host"]

COOKIE = "ohd_view_token"
TOKEN_MIN = 16  # characters: secrets.token_urlsafe(32) gives 43
_TOKEN_RE = re.compile(r"[A-Za-z0-9_\-.~]{%d,256}" % TOKEN_MIN)


def new_token() -> str:
    """A fresh random token (256 bits, URL-safe).

    Returns
    -------
    str
        43 characters of ``secrets.token_urlsafe(32)``.
    """
    return secrets.token_urlsafe(32)


def check_token(token: object) -> str:
    """The token if it is acceptable: 16 to 256 URL-safe characters (it goes in a URL and a cookie).

    Parameters
    ----------
    token : str
        The shared token.

    Returns
    -------
    str
        ``token``.
    """
    if not isinstance(token, str) or not _TOKEN_RE.fullmatch(token):
        n = len(token) if isinstance(token, str) else None
        # the token is a secret: the message says what is wrong with it, not what it is
        raise InputError(f"the view token must be {TOKEN_MIN} to 256 characters from A-Z a-z 0-9 _ - . ~ "
                         f"(got {'a ' + type(token).__name__ if n is None else f'{n} characters'}); "
                         "--new-token makes one")
    return token


class AuthProxy:
    """Serve ``host:port`` and forward requests carrying ``token`` to the viser server at
    ``upstream_host:upstream_port`` (see the module docstring). Runs in its own thread with its own event loop.

    Parameters
    ----------
    upstream_port : int
        viser's port on ``upstream_host``.
    token : str
        The shared token (see :func:`check_token`).
    host : str
        Address to bind (the public one).
    port : int
        Port to bind; 0 picks a free one.
    upstream_host : str
        viser's address (loopback).
    timeout : float
        How long to wait for the bind and for viser's answers [s].

    Attributes
    ----------
    refused : int
        Requests refused so far (no, wrong token or a foreign origin).
    forwarded : int
        HTTP requests forwarded so far.
    sockets : int
        WebSocket connections forwarded so far.
    """

    def __init__(self, upstream_port: int, token: str, *, host: str, port: int = 0,
                 upstream_host: str = "127.0.0.1", timeout: float = 10.0) -> None:
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise InputError(f"port must be an int in [0, 65535], got {port!r}")
        self._token = check_token(token).encode()
        self.host, self.upstream = host, (upstream_host, int(upstream_port))
        self.timeout = timeout
        self.refused = self.forwarded = self.sockets = 0
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._server = None
        self._port = 0
        self._thread = threading.Thread(target=self._run, args=(port,), name="ohd-view-proxy", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout) or self._error is not None:
            self.close()
            raise ViewError(f"the view's proxy could not bind {host}:{port}: {self._error or 'timed out'}")

    @property
    def port(self) -> int:
        """The bound port."""
        return self._port

    @property
    def url(self) -> str:
        """The address to open, token included (print it once; it is the key). Bound to every interface
        (0.0.0.0, ::), the address is this machine's on the network, which another machine can open."""
        h = reachable_host(self.host)
        host = f"[{h}]" if ":" in h else h
        return f"http://{host}:{self._port}/?token={self._token.decode()}"

    # ------------------------------------------------------------------------------------------------ serving
    def _run(self, port: int) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._start(port))
        except BaseException as exc:  # noqa: BLE001 - reported to the constructor
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()
        self._loop.run_until_complete(self._loop.shutdown_asyncgens())
        self._loop.close()

    async def _start(self, port: int) -> None:
        from websockets.asyncio.server import serve

        self._server = await serve(
            self._pump, self.host, port, process_request=self._gate, compression=None, max_size=50 * 2**20,
            # the client offers viser-v<version>; pass the same on (viser checks it)
            select_subprotocol=lambda _c, offered: next((p for p in offered if p.startswith("viser-v")), None))
        self._port = int(self._server.sockets[0].getsockname()[1])

    def _authorised(self, request: object) -> tuple[bool, bool]:
        """(token valid, token came in the query) for a request."""
        query = parse_qs(urlsplit(request.path).query).get("token", [])
        jar = http.cookies.SimpleCookie()
        for h in request.headers.get_all("Cookie"):
            try:
                jar.load(h)
            except http.cookies.CookieError:
                continue  # a malformed cookie header is no token
        cookie = [jar[COOKIE].value] if COOKIE in jar else []
        ok = lambda v: hmac.compare_digest(v.encode("utf-8", "replace"), self._token)  # noqa: E731
        in_query = any(ok(v) for v in query)
        return in_query or any(ok(v) for v in cookie), in_query

    async def _gate(self, connection: object, request: object) -> object:
        """websockets' process_request: refuse, forward the HTTP request, or let the WebSocket handshake go on."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        ok, in_query = self._authorised(request)
        if not ok:
            self.refused += 1
            return connection.respond(http.HTTPStatus.UNAUTHORIZED,
                                      "ohd view: token required (open the address ohd printed, with ?token=)\n")
        if request.headers.get("Upgrade", "").lower() == "websocket":
            origin = request.headers.get("Origin")
            if origin is not None and urlsplit(origin).netloc != request.headers.get("Host"):
                self.refused += 1
                return connection.respond(http.HTTPStatus.FORBIDDEN, "ohd view: foreign origin\n")
            return None
        try:
            status, headers, body = await asyncio.to_thread(
                self._fetch, urlsplit(request.path).path or "/", request.headers.get("Accept-Encoding", ""))
        except OSError as exc:
            return connection.respond(http.HTTPStatus.BAD_GATEWAY, f"ohd view: the view does not answer ({exc})\n")
        self.forwarded += 1
        out = Headers(headers)
        out["Content-Length"] = str(len(body))
        out["Cache-Control"] = "no-store"
        if in_query:
            out["Set-Cookie"] = f"{COOKIE}={self._token.decode()}; HttpOnly; SameSite=Strict; Path=/"
        return Response(status, http.HTTPStatus(status).phrase, out, body)

    def _fetch(self, path: str, accept_encoding: str) -> tuple[int, list, bytes]:
        """GET ``path`` from viser (the token's query is not passed on)."""
        conn = http.client.HTTPConnection(*self.upstream, timeout=self.timeout)
        try:
            conn.request("GET", path, headers={"Accept-Encoding": "gzip" if "gzip" in accept_encoding else "identity"})
            r = conn.getresponse()
            body = r.read()
            keep = ("Content-Type", "Content-Encoding")
            return r.status, [(k, v) for k, v in r.getheaders() if k in keep], body
        finally:
            conn.close()

    async def _pump(self, connection: object) -> None:
        """A WebSocket that passed the gate: join it to one of viser's and copy messages both ways."""
        from websockets.asyncio.client import connect

        self.sockets += 1
        sub = [connection.subprotocol] if connection.subprotocol else None
        async with connect(f"ws://{self.upstream[0]}:{self.upstream[1]}", subprotocols=sub, compression=None,
                           max_size=None, open_timeout=self.timeout) as up:
            async def copy(src: object, dst: object) -> None:
                async for msg in src:
                    await dst.send(msg)

            tasks = [asyncio.ensure_future(copy(connection, up)), asyncio.ensure_future(copy(up, connection))]
            _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in pending:
                t.cancel()

    def close(self) -> None:
        """Stop serving and end the thread."""
        async def stop() -> None:
            if self._server is not None:
                self._server.close()
                await self._server.wait_closed()
            self._loop.stop()

        if self._thread.is_alive() and self._loop.is_running():
            asyncio.run_coroutine_threadsafe(stop(), self._loop)
        self._thread.join(self.timeout)


def reachable_host(host: str) -> str:
    """The address another machine uses to reach a server bound to ``host``: ``host`` itself, except for the
    wildcards 0.0.0.0 and :: (every interface), which no client can open: then this machine's address on the
    route to the outside (a UDP socket's connect picks the interface and sends nothing), else its host name.

    Parameters
    ----------
    host : str
        The bound address.

    Returns
    -------
    str
        An address or host name to put in the URL.
    """
    import socket

    if host not in ("0.0.0.0", "::", ""):
        return host
    fam, probe = (socket.AF_INET6, "2001:db8::1") if host == "::" else (socket.AF_INET, "192.0.2.1")  # documentation nets
    try:
        with socket.socket(fam, socket.SOCK_DGRAM) as s:
            s.connect((probe, 9))
            addr = s.getsockname()[0]
        if addr and not addr.startswith("127.") and addr != "::1":
            return addr
    except OSError:
        pass
    return socket.gethostname()


def serve_view(spec: object, *, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
               on_target: object = None) -> tuple:
    """Start the view's server: viser on loopback, and with a token the :class:`AuthProxy` on ``host:port``.

    Parameters
    ----------
    spec : SceneSpec
        The scene.
    host : str
        Without a token: a loopback address (anything else is refused). With one: the address the proxy binds.
    port : int
        Port of the page (viser's without a token, the proxy's with one); 0 picks a free one.
    token : str or None
        The shared token; None serves loopback only, without one.
    on_target : callable or None
        See :class:`~origami_haptics.view.server.ViewServer`.

    Returns
    -------
    server : ViewServer
    proxy : AuthProxy or None
    url : str
        The address to open (with the token, if any).
    port : int
        The page's port.
    """
    from origami_haptics.view.server import ViewServer

    if token is None:
        server = ViewServer(spec, host=host, port=port, on_target=on_target)  # type: ignore[arg-type]
        return server, None, server.url, server.port
    check_token(token)
    server = ViewServer(spec, port=0, on_target=on_target)  # type: ignore[arg-type]
    try:
        proxy = AuthProxy(server.port, token, host=host, port=port)
    except BaseException:
        server.close()
        raise
    return server, proxy, proxy.url, proxy.port
