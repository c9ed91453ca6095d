"""The local web application of ``airsar play``: the page (plain HTML, JavaScript and a
canvas, shipped with the package) and one WebSocket per browser tab, each tab playing its own
episodes.

Only the server writes the store. The page can send nothing but the messages of
:mod:`evaluation.people.protocol`; it never names a file, and the only files served are the
page's own. WebSockets from pages of another origin are refused, and so are requests that
name this server by another host (DNS rebinding), so another site open in the same browser
cannot play (or write) here.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import sys
import threading
import traceback
import webbrowser
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

try:
    import uvicorn
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.middleware.trustedhost import TrustedHostMiddleware
    from starlette.requests import Request
    from starlette.responses import HTMLResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect
except ImportError as exc:  # pragma: no cover - exercised without the extra
    raise ImportError(f"airsar play needs its web server ({exc.name} is missing): "
                      "pip install 'airsar-marl[play]'") from None

from evaluation.people.protocol import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    Move,
    Quit,
    Refused,
    Start,
    parse_message,
)
from evaluation.people.session import PlayedEpisode, PlaySettings, warm_up_drone
from evaluation.results.store import ResultsStore

#: Tabs that may play at once.
MAX_CONNECTIONS = 64
#: Largest WebSocket frame accepted (bytes); messages are far smaller.
MAX_FRAME = 4096
_LOOPBACK = ("127.0.0.1", "localhost", "::1")
_HEADERS = {"Content-Security-Policy": "default-src 'self'; img-src 'self' data:",
            "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer",
            "Cache-Control": "no-store"}


class PlayServer:
    """The application's state: the study's settings, its validated configuration, the store
    and the episodes being played."""

    def __init__(self, settings: PlaySettings, store_path: str | os.PathLike,
                 host: str = DEFAULT_HOST) -> None:
        self.settings = settings
        self.host = host
        self.base_config = settings.base_config()  # refuse a bad study before serving
        self.store = ResultsStore(store_path)
        self.live: set[PlayedEpisode] = set()
        self.connections = 0
        #: set once the server is shutting down (uvicorn closes the tabs' sockets first)
        self.stopping = False

    def app(self) -> Starlette:
        static = StaticFiles(packages=[("evaluation.people", "static")])
        routes = [Route("/", self.index), Mount("/static", static, name="static"),
                  WebSocketRoute("/ws", self.socket)]

        @contextlib.asynccontextmanager
        async def lifespan(app: Starlette):
            yield
            for episode in list(self.live):  # whatever is still open is kept as abandoned
                await asyncio.to_thread(episode.abandon, "server stopped")
            self.store.close()

        # a page that reaches this server under another name (DNS rebinding) is refused
        hosts = ["*"] if self.host in ("0.0.0.0", "::", "") else \
            sorted({self.host, *_LOOPBACK})
        return Starlette(routes=routes, lifespan=lifespan,
                         middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=hosts)])

    async def index(self, request: Request) -> HTMLResponse:
        page = (resources.files("evaluation.people") / "static" / "index.html").read_text()
        return HTMLResponse(page, headers=_HEADERS)

    async def socket(self, ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        if origin is not None and urlsplit(origin).netloc != ws.headers.get("host"):
            await ws.close(code=1008, reason="cross-origin connections are refused")
            return
        await ws.accept()
        if self.connections >= MAX_CONNECTIONS:
            await ws.send_json({"type": "refused", "reason": f"{MAX_CONNECTIONS} tabs are "
                                "playing already; close one"})
            await ws.close(code=1013)
            return
        self.connections += 1
        tab = _Tab(self, ws)
        try:
            await tab.run()
        finally:
            self.connections -= 1
            await tab.leave("server stopped" if self.stopping else "page closed")


class _Tab:
    """One browser tab: its messages in order, its current episode and the step's timer."""

    def __init__(self, server: PlayServer, ws: WebSocket) -> None:
        self.server, self.ws = server, ws
        self.episode: PlayedEpisode | None = None
        self.timer: asyncio.Task | None = None
        self.turn = asyncio.Lock()  # a move and the step's time-out never interleave

    async def run(self) -> None:
        settings = self.server.settings
        await self.send({"type": "welcome", "role": settings.role,
                         "participant": settings.participant,
                         "participant_fixed": settings.participant is not None,
                         "condition": settings.condition, "scenario": settings.scenario,
                         "drones": settings.drones})
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            text = message.get("text")
            await self.guarded(lambda text=text, message=message: self.handle(
                parse_message(text if text is not None else message.get("bytes"))))

    async def guarded(self, work: Callable[[], Awaitable[None]]) -> None:
        """Run ``work`` in turn: a refusal goes back to the page; a fault of ours is printed,
        the episode kept as abandoned and the page told, and the tab keeps being served."""
        try:
            async with self.turn:
                await work()
        except Refused as exc:
            await self.send({"type": "refused", "reason": str(exc)})
        except Exception as exc:
            traceback.print_exc()
            await self.leave(f"server error: {type(exc).__name__}: {exc}")
            self.episode = None
            await self.send({"type": "error", "reason": "the server failed "
                             f"({type(exc).__name__}: {exc}); the episode was stored as "
                             "abandoned; start another"})

    async def handle(self, message: Start | Move | Quit) -> None:
        if isinstance(message, Start):
            await self.start(message)
        elif isinstance(message, Quit):
            if self.episode is None or self.episode.done:
                raise Refused("no episode is running")
            await self.leave("quit")
            trial, key = self.episode.trial, self.episode.episode_key
            self.episode = None
            await self.send({"type": "over", "success": False, "outcome": "quit",
                             "steps": None, "trial": trial, "episode": key})
        else:
            if self.episode is None:
                raise Refused("no episode is running; start one first")
            await asyncio.to_thread(self.episode.move, message)
            await self.after_step()

    async def start(self, message: Start) -> None:
        if self.episode is not None and not self.episode.done:
            raise Refused("an episode is running; finish it (or quit) first")
        fixed = self.server.settings.participant
        if fixed is not None and message.participant not in (None, fixed):
            raise Refused(f"this server records participant {fixed!r}; start another "
                          "server (airsar play --participant ...) for someone else")
        participant = message.participant or fixed
        if participant is None:
            raise Refused("give a participant id")
        self.episode = await asyncio.to_thread(
            PlayedEpisode, self.server.settings, self.server.base_config, participant,
            self.server.store)
        self.server.live.add(self.episode)
        await self.send(self.episode.map_message())
        await self.after_step()

    async def after_step(self) -> None:
        """Show the new step (and time it), or the end."""
        self.cancel_timer()
        episode = self.episode
        if episode.done:
            self.server.live.discard(episode)
            await self.send(episode.over_message())
            return
        await self.send(await asyncio.to_thread(episode.view))
        self.timer = asyncio.create_task(self.expire(episode, episode.step))

    async def expire(self, episode: PlayedEpisode, step: int) -> None:
        await asyncio.sleep(episode.limit_s)

        async def time_out() -> None:
            if episode is self.episode and await asyncio.to_thread(episode.time_out, step):
                await self.send({"type": "timeout", "step": step})
                await self.after_step()
        await self.guarded(time_out)

    def cancel_timer(self) -> None:
        if self.timer is not None and self.timer is not asyncio.current_task():
            self.timer.cancel()
        self.timer = None

    async def leave(self, why: str) -> None:
        self.cancel_timer()
        if self.episode is not None:
            await asyncio.to_thread(self.episode.abandon, why)
            self.server.live.discard(self.episode)

    async def send(self, message: dict[str, Any]) -> None:
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):  # the page went away
            await self.ws.send_text(json.dumps(message))


def listen(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one), or a ValueError naming it."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise ValueError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
    sock.listen(128)
    return sock


def address(sock: socket.socket) -> str:
    """The page's address on a socket of :func:`listen`."""
    host, port = sock.getsockname()[:2]
    return f"http://[{host}]:{port}/" if sock.family == socket.AF_INET6 else \
        f"http://{host}:{port}/"


def uvicorn_server(server: PlayServer) -> uvicorn.Server:
    config = uvicorn.Config(server.app(), log_level="warning", access_log=False,
                            ws_max_size=MAX_FRAME, lifespan="on")
    return _StudyServer(config, server)


def serve(settings: PlaySettings, store_path: str | os.PathLike, host: str = DEFAULT_HOST,
          port: int = DEFAULT_PORT, open_browser: bool = True) -> None:
    """Serve the study until interrupted; prints the address (``--port 0``: a free port) once
    the live drone is warmed up (its kernels compiled: see :func:`warm_up_drone`)."""
    server = PlayServer(settings, store_path, host)
    warm_up_drone(server.base_config)
    sock = listen(host, port)
    url = address(sock)
    print(f"airsar play: serving {url} ({settings.role}, scenario {settings.scenario}, "
          f"participant {settings.participant or 'asked by the page'}); episodes go to "
          f"{os.fspath(store_path)}; Ctrl-C stops", flush=True)
    if host not in _LOOPBACK:
        print(f"airsar play: listening on {host}: anyone who can reach this machine can "
              "play and add episodes to the store", file=sys.stderr, flush=True)
    if open_browser:
        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    uvicorn_server(server).run(sockets=[sock])


class _StudyServer(uvicorn.Server):
    """uvicorn's server, telling the study when it starts to shut down, so the episodes it
    closes are stored as stopped by the server rather than by the person."""

    def __init__(self, config: uvicorn.Config, study: PlayServer) -> None:
        super().__init__(config)
        self.study = study

    def handle_exit(self, sig: int, frame: Any) -> None:
        self.study.stopping = True
        super().handle_exit(sig, frame)
