"""The live view's participant mode: a participant's page (the 3-D scene beside instructions, two answer buttons and
the arrow keys, progress, breaks with a continue button, a STOP button and the space bar, a heartbeat) and an
experimenter's page (the participant code, the current trial and its stimulus, progress, recent responses, the live
force and a STOP button), each at its own address behind its own token, on 127.0.0.1 only.

:class:`PanelServer` only serves and checks: what the pages show and what their buttons do belong to the object
passed in, which follows :class:`PanelProtocol` (``ohd study run`` passes the study's page responder; the view does
not import the study). Every request must carry its page's token (``?token=``; the participant's does not open the
experimenter's page, nor the other way round: the participant must not see the stimulus). What a page sends is
untrusted: a body over 4 KiB, bad JSON, an answer other than −1 / +1 or to a trial not asked are refused with a JSON
``{"error": ...}`` that says why (400, 409, 413), a missing or wrong token with 403, an unknown path with 404.

The scene is the view's own viser page (a :class:`~origami_haptics.view.process.ViewProcess`, non-interactive) in an
iframe that takes no pointer or keyboard focus, so the arrow keys and the space bar always reach the panel. The
participant's page sends a heartbeat every 100 ms and, as it closes, a last ``/bye``; the protocol object turns them
into the run's heartbeat. The server runs in threads of the calling process (each request a few hundred µs of
Python; about 25 a second with both pages open).
"""

from __future__ import annotations

import html
import json
import secrets
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Protocol
from urllib.parse import parse_qs, urlsplit

from origami_haptics.errors import InputError, PanelRequestError

__all__ = ["PanelProtocol", "PanelServer", "participant_page", "experimenter_page", "MAX_BODY"]

#: Largest request body accepted [bytes].
MAX_BODY = 4096
_LOOPBACK_PREFIXES = ("http://127.0.0.1:", "http://localhost:", "http://[::1]:")


class PanelProtocol(Protocol):
    """What :class:`PanelServer` reads and calls (study.page.PageResponder is one). Called from the server's
    threads: an implementation locks what it shares with its run.

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated; each implementation documents its own constructor.
    """

    def participant_state(self) -> dict:
        """The participant's page's content: ``title``, ``text``, ``progress``, ``neg`` / ``pos`` (the two
        answers' labels), ``asking`` (the trial number asked, or None), ``resting`` (bool), ``stopped`` (bool).

        Returns
        -------
        dict
        """

    def experimenter_state(self) -> dict:
        """The experimenter's page's content (JSON values): ``participant``, ``progress``, ``trial`` (a dict),
        ``asking``, ``resting``, ``recent`` (a list of dicts), ``page_alive``, ``stopped_by``, ``live`` (``t`` [s],
        ``command`` and ``achieved`` (Fx, Fy, Fz [N], Mz [N·mm]), ``currents`` [mA]; or None).

        Returns
        -------
        dict
        """

    def on_beat(self) -> None:
        """A heartbeat of the participant's page."""

    def on_close(self) -> None:
        """The participant's page is closing."""

    def on_stop(self, who: str) -> None:
        """STOP pressed.

        Parameters
        ----------
        who : str
            "the participant" or "the experimenter".
        """

    def on_continue(self) -> None:
        """Continue pressed (a break ends)."""

    def on_answer(self, trial: int, answer: int) -> None:
        """An answer, already checked to be an int trial and −1 or +1.

        Parameters
        ----------
        trial : int
        answer : int

        Raises
        ------
        ValueError
            Refused (e.g. not the trial asked): the page gets 409 and the message.
        """


_STYLE = """body{font-family:sans-serif;margin:0;display:flex;height:100vh}
#scene{flex:1;border:0;pointer-events:none}#panel{width:24em;padding:1em 1.5em;overflow:auto;text-align:center}
button{font-size:1.4em;margin:.4em;padding:.5em 1em}.stop{background:#c00;color:#fff;font-weight:bold}
table{border-collapse:collapse;margin:auto}td,th{padding:.15em .5em;border-bottom:1px solid #ddd;text-align:right}"""

_PARTICIPANT_JS = """const tok=new URLSearchParams(location.search).get('token');let st={};
function post(p,b){return fetch('/'+p+'?token='+tok,{method:'POST',body:JSON.stringify(b)})}
function send(a){if(st.asking!==null&&st.asking!==undefined)post('answer',{trial:st.asking,answer:a})}
function stop(){post('stop',{})}
document.onkeydown=e=>{if(e.key==' '){e.preventDefault();stop()}
 if(e.key=='ArrowLeft'){e.preventDefault();send(-1)}if(e.key=='ArrowRight'){e.preventDefault();send(1)}};
addEventListener('pagehide',()=>navigator.sendBeacon('/bye?token='+tok,'{}'));
setInterval(()=>post('beat',{}).catch(()=>{}),100);
setInterval(async()=>{try{const r=await fetch('/state?token='+tok);st=await r.json()}catch(e){
 text.textContent='The run has ended (or the connection was lost).';answer.hidden=true;return}
 title.textContent=st.title;text.textContent=st.stopped?'Stopped: the force is off.':st.text;
 progress.textContent=st.progress;neg.textContent=st.neg;pos.textContent=st.pos;
 answer.hidden=st.asking===null||st.stopped;rest.hidden=!st.resting},150);"""

_EXPERIMENTER_JS = """const tok=new URLSearchParams(location.search).get('token');
const f=v=>v===null||v===undefined?'–':(typeof v=='number'?(+v.toPrecision(4)).toString():String(v));
function stop(){fetch('/experimenter/stop?token='+tok,{method:'POST',body:'{}'})}
setInterval(async()=>{let s;try{s=await(await fetch('/experimenter/state?token='+tok)).json()}catch(e){
 status.textContent='the run has ended (or the connection was lost)';return}
 who.textContent=s.participant;progress.textContent=s.progress;
 status.textContent=s.stopped_by?('STOPPED by '+s.stopped_by+': force off'):(s.resting?'break':
  (s.asking!==null?'waiting for the answer to trial '+s.asking:'trial running'))+(s.page_alive?'':' · participant page GONE');
 trial.textContent=Object.entries(s.trial).map(([k,v])=>k+' '+f(v)).join(' · ');
 live.textContent=s.live?('t '+s.live.t.toFixed(3)+' s · command F ('+s.live.command.slice(0,3).map(f).join(', ')+
  ') N, Mz '+f(s.live.command[3])+' N·mm · achieved Fz '+f(s.live.achieved[2])+' N, Mz '+f(s.live.achieved[3])+
  ' N·mm · currents '+s.live.currents.map(v=>v.toFixed(0)).join(', ')+' mA'):'no tick yet';
 const keys=s.recent.length?Object.keys(s.recent[0]):[];
 recent.innerHTML='';const h=recent.insertRow();for(const k of keys){const c=document.createElement('th');
  c.textContent=k;h.appendChild(c)}
 for(const r of s.recent){const row=recent.insertRow();for(const k of keys)row.insertCell().textContent=f(r[k])}},200);"""


def participant_page(scene_url: str | None = None) -> str:
    """The participant's page (HTML): the panel, and beside it the scene at ``scene_url`` if given.

    Parameters
    ----------
    scene_url : str or None
        The view's loopback address (``http://127.0.0.1:PORT``, ``localhost`` or ``[::1]``); None: the panel alone.

    Returns
    -------
    str
    """
    scene = "" if scene_url is None else f'<iframe id="scene" src="{html.escape(scene_url)}" tabindex="-1"></iframe>'
    return (f'<!doctype html><html><head><meta charset="utf-8"><title>study</title><style>{_STYLE}</style></head>'
            f'<body>{scene}<div id="panel"><h2 id="title">study</h2><p id="text">connecting…</p>'
            '<p id="progress"></p><div id="answer" hidden><button onclick="send(-1)">&larr; <span id="neg"></span>'
            '</button><button onclick="send(1)"><span id="pos"></span> &rarr;</button></div>'
            '<div id="rest" hidden><button onclick="post(\'continue\',{})">continue</button></div>'
            '<p><button id="stop" class="stop" onclick="stop()">STOP (space)</button></p></div>'
            f'<script>{_PARTICIPANT_JS}</script></body></html>')


def experimenter_page() -> str:
    """The experimenter's page (HTML).

    Returns
    -------
    str
    """
    return (f'<!doctype html><html><head><meta charset="utf-8"><title>study: experimenter</title><style>{_STYLE}'
            '</style></head><body><div id="panel" style="width:auto;flex:1"><h2>participant <span id="who"></span>'
            '</h2><p id="progress"></p><p id="status"></p><p id="trial"></p><p id="live"></p>'
            '<p><button class="stop" onclick="stop()">STOP</button></p><h3>recent responses</h3>'
            f'<table id="recent"></table></div><script>{_EXPERIMENTER_JS}</script></body></html>')


class PanelServer:
    """Serve the participant's and the experimenter's pages for ``desk`` on 127.0.0.1 (module docstring).

    Parameters
    ----------
    desk : PanelProtocol
        What the pages show and what their buttons call.
    scene_url : str or None
        The view's loopback address, shown beside the participant's panel; None: the panel alone.
    port : int
        0: any free port.

    Attributes
    ----------
    token, experimenter_token : str
        The two pages' tokens (each 22 URL-safe characters, 128 bits).
    refused : int
        Requests refused so far (any reason).
    """

    def __init__(self, desk: PanelProtocol, *, scene_url: str | None = None, port: int = 0) -> None:
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise InputError(f"port must be an int in [0, 65535], got {port!r}")
        if scene_url is not None and not scene_url.startswith(_LOOPBACK_PREFIXES):
            raise InputError(f"the scene beside the participant's panel must be the view's loopback address "
                             f"({', '.join(p + 'PORT' for p in _LOOPBACK_PREFIXES)}), got {scene_url!r}")
        self.desk, self.scene_url = desk, scene_url
        self.token, self.experimenter_token = secrets.token_urlsafe(16), secrets.token_urlsafe(16)
        self.refused = 0
        self.server = ThreadingHTTPServer(("127.0.0.1", port), _handler(self))
        self.server.daemon_threads = True
        self._thread = threading.Thread(target=self.server.serve_forever, args=(0.05,), name="ohd-panel", daemon=True)
        self._thread.start()

    @property
    def base(self) -> str:
        """``http://127.0.0.1:PORT``."""
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    @property
    def url(self) -> str:
        """The participant's page, with its token."""
        return f"{self.base}/?token={self.token}"

    @property
    def experimenter_url(self) -> str:
        """The experimenter's page, with its token."""
        return f"{self.base}/experimenter?token={self.experimenter_token}"

    def close(self) -> None:
        """Stop serving."""
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(5.0)


#: (method, path) → (whose token, action).
_ROUTES = {("GET", "/"): ("p", "page"), ("GET", "/state"): ("p", "state"), ("POST", "/beat"): ("p", "beat"),
           ("POST", "/answer"): ("p", "answer"), ("POST", "/continue"): ("p", "continue"),
           ("POST", "/stop"): ("p", "stop"), ("POST", "/bye"): ("p", "bye"),
           ("GET", "/experimenter"): ("e", "page"), ("GET", "/experimenter/state"): ("e", "state"),
           ("POST", "/experimenter/stop"): ("e", "stop")}


def _answer_of(body: object) -> tuple[int, int]:
    """The (trial, answer) of an answer's body, or why not."""
    if not isinstance(body, dict):
        raise PanelRequestError(400, f"an answer is a JSON object {{\"trial\": N, \"answer\": -1 or 1}}, got {body!r:.80}")
    trial, answer = body.get("trial"), body.get("answer")
    if not isinstance(trial, int) or isinstance(trial, bool) or trial < 1:
        raise PanelRequestError(400, f"trial must be an integer ≥ 1, got {trial!r:.40}")
    if not isinstance(answer, int) or isinstance(answer, bool) or answer not in (-1, 1):
        raise PanelRequestError(400, f"answer must be -1 or 1, got {answer!r:.40}")
    return trial, answer


def _handler(panel: PanelServer) -> type:
    desk = panel.desk

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *a: object) -> None:  # quiet: the run's terminal is the experimenter's
            pass

        def _reply(self, status: int, body: bytes, kind: str = "application/json") -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            if kind.startswith("text/html"):
                u = urlsplit(panel.scene_url or "")
                frame = f"{u.scheme}://{u.netloc}" if panel.scene_url else "'none'"
                self.send_header("Content-Security-Policy", "default-src 'self'; script-src 'unsafe-inline'; "
                                 f"style-src 'unsafe-inline'; frame-src {frame}; frame-ancestors 'none'")
            self.end_headers()
            self.wfile.write(body)

        def _route(self, method: str) -> tuple[str, str]:
            parts = urlsplit(self.path)
            route = _ROUTES.get((method, parts.path))
            if route is None:
                raise PanelRequestError(404, f"no {method} {parts.path} here")
            want = panel.token if route[0] == "p" else panel.experimenter_token
            got = parse_qs(parts.query).get("token", [""])[0]
            if not secrets.compare_digest(got.encode("utf-8", "replace"), want.encode()):
                raise PanelRequestError(403, "token required: open the address ohd study run printed (with ?token=)")
            return route

        def _body(self) -> object:
            try:
                n = int(self.headers.get("Content-Length") or 0)
            except ValueError:
                raise PanelRequestError(400, "Content-Length must be an integer") from None
            if not 0 <= n <= MAX_BODY:
                raise PanelRequestError(413, f"a body of {n} bytes is over the limit of {MAX_BODY}")
            try:
                return json.loads(self.rfile.read(n) or b"{}")
            except ValueError:
                raise PanelRequestError(400, "the body must be JSON") from None

        def _serve(self, method: str) -> None:
            try:
                who, action = self._route(method)
                body = self._body() if method == "POST" else None
                if action == "page":
                    page = participant_page(panel.scene_url) if who == "p" else experimenter_page()
                    return self._reply(200, page.encode(), "text/html; charset=utf-8")
                if action == "state":
                    st = desk.participant_state() if who == "p" else desk.experimenter_state()
                    return self._reply(200, json.dumps(st).encode())
                if action == "answer":
                    try:
                        desk.on_answer(*_answer_of(body))
                    except ValueError as exc:
                        raise PanelRequestError(409, str(exc)) from None
                else:
                    {"beat": desk.on_beat, "bye": desk.on_close, "continue": desk.on_continue,
                     "stop": lambda: desk.on_stop("the participant" if who == "p" else "the experimenter")}[action]()
                self._reply(200, b"{}")
            except PanelRequestError as exc:
                panel.refused += 1
                self._reply(exc.status, json.dumps({"error": str(exc)}).encode())

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            self._serve("GET")

        def do_POST(self) -> None:  # noqa: N802
            self._serve("POST")

    return Handler
