"""The participant's page: a small web page on the loopback address, behind a token, through which a participant
answers (buttons or the arrow keys), sees instructions, progress and breaks, and can press stop.

It is a standalone page of ``ohd study run --participant P01`` (not the live 3-D view's participant mode, and
there is no experimenter page yet). The page sends a heartbeat every 100 ms; :meth:`PageResponder.alive` is true
while the last one is younger than ``timeout`` (wall clock), so a closed or frozen page is a lapsed heartbeat and
the run fades the force out and stops (study.ticks.Guard). The stop button sets a flag that the run checks before
every tick. Only 127.0.0.1 is served; every request must carry the token.
"""

from __future__ import annotations

import json
import math
import secrets
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

import numpy as np

from origami_haptics.errors import StudyFileError

__all__ = ["PageResponder", "PAGE", "labels_for"]

PAGE = """<!doctype html><html><head><meta charset="utf-8"><title>study</title><style>
body{font-family:sans-serif;max-width:40em;margin:3em auto;text-align:center}
button{font-size:1.6em;margin:.5em;padding:.6em 1.2em}#stop{background:#c00;color:#fff}
</style></head><body><h2 id="title">study</h2><p id="text">connecting…</p><p id="progress"></p>
<div id="answer" hidden><button onclick="send(-1)">&larr; <span id="neg"></span></button>
<button onclick="send(1)"><span id="pos"></span> &rarr;</button></div>
<div id="rest" hidden><button onclick="post('continue',{})">continue</button></div>
<p><button id="stop" onclick="post('stop',{})">STOP (space)</button></p><script>
const tok=new URLSearchParams(location.search).get('token');let st={};
function post(p,b){return fetch('/'+p+'?token='+tok,{method:'POST',body:JSON.stringify(b)})}
function send(a){if(st.asking!==null&&st.asking!==undefined)post('answer',{trial:st.asking,answer:a})}
document.onkeydown=e=>{if(e.key==' ')post('stop',{});if(e.key=='ArrowLeft')send(-1);if(e.key=='ArrowRight')send(1)};
setInterval(()=>post('beat',{}),100);
setInterval(async()=>{const r=await fetch('/state?token='+tok);st=await r.json();
title.textContent=st.title;text.textContent=st.text;progress.textContent=st.progress;neg.textContent=st.neg;
pos.textContent=st.pos;answer.hidden=st.asking===null;rest.hidden=!st.resting},150);
</script></body></html>"""


class PageResponder:
    """The participant's side through the page (study.ticks.Responder, plus ``answer`` and ``rest``).

    Parameters
    ----------
    title, instructions : str
    labels : (str, str)
        The two answers' labels (−1, +1), e.g. ("counter-clockwise", "clockwise").
    port : int
        0: any free port.
    timeout : float [s]
        Heartbeat age after which the page counts as gone (wall clock).
    answer_timeout : float [s]
        How long :meth:`answer` waits.
    """

    def __init__(self, title: str, instructions: str, labels: tuple[str, str], *, port: int = 0,
                 timeout: float = 0.5, answer_timeout: float = 600.0) -> None:
        self.token = secrets.token_urlsafe(16)
        self.timeout, self.answer_timeout = float(timeout), float(answer_timeout)
        self._lock = threading.Condition()
        self._beat = -math.inf
        self._stop = False
        self._answer: tuple[int, int, float] | None = None
        self._continue = False
        self.state = {"title": title, "text": instructions, "progress": "", "neg": labels[0], "pos": labels[1],
                      "asking": None, "resting": False}
        self.trial = 0
        self.server = ThreadingHTTPServer(("127.0.0.1", int(port)), self._handler())
        self.server.daemon_threads = True
        self._thread = threading.Thread(target=self.server.serve_forever, name="study-page", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The page's address with its token."""
        return f"http://127.0.0.1:{self.server.server_address[1]}/?token={self.token}"

    def wait_ready(self, timeout: float) -> None:
        """Wait until the page sends its first heartbeat (at most ``timeout`` seconds).

        Parameters
        ----------
        timeout : float [s]
            Wall-clock time to wait.

        Raises
        ------
        StudyFileError
            No page within ``timeout``.
        """
        end = time.monotonic() + timeout
        with self._lock:
            while not self.alive(0.0):
                if time.monotonic() > end:
                    raise StudyFileError(f"the participant's page did not open within {timeout:g} s ({self.url})")
                self._lock.wait(0.05)

    def close(self) -> None:
        """Stop serving."""
        self.server.shutdown()
        self.server.server_close()

    # -- Responder ------------------------------------------------------------------------------------------------

    def alive(self, t: float) -> bool:  # noqa: ARG002 - the page's heartbeat is wall-clock
        """Whether the page's last heartbeat is younger than ``timeout`` (wall clock).

        Parameters
        ----------
        t : float [s]
            Pipeline time (unused: the page's heartbeat is wall-clock).

        Returns
        -------
        bool
        """
        return time.monotonic() - self._beat < self.timeout

    def stop_requested(self, t: float) -> bool:  # noqa: ARG002
        """Whether the participant pressed stop (at any time since the page opened).

        Parameters
        ----------
        t : float [s]
            Pipeline time (unused).

        Returns
        -------
        bool
        """
        return self._stop

    def answer(self, condition: str, delivered: float, rng: np.random.Generator) -> tuple[int, float]:  # noqa: ARG002
        """Wait for the participant's answer to the trial just presented.

        Parameters
        ----------
        condition : str
        delivered : float
        rng : numpy.random.Generator
            Unused: the participant answers (same call as the simulated participant's).

        Returns
        -------
        (int, float)
            The answer (−1 or +1, the labels' order) and the response time [s] (wall clock, from the question).

        Raises
        ------
        StudyStopped
            Stop pressed, the page gone for longer than ``timeout``, or no answer within ``answer_timeout``.
        """
        from origami_haptics.study.ticks import StudyStopped

        self.trial += 1
        t0 = time.monotonic()
        with self._lock:
            self._answer = None
            self.state.update(asking=self.trial, text="Which way? Answer with the buttons or the arrow keys.")
            while self._answer is None or self._answer[0] != self.trial:
                if self._stop:
                    raise StudyStopped("the participant pressed stop")
                if not self.alive(0.0) and time.monotonic() - t0 > self.timeout:
                    raise StudyStopped("the participant's page stopped answering")
                if time.monotonic() - t0 > self.answer_timeout:
                    raise StudyStopped(f"no answer within {self.answer_timeout:g} s")
                self._lock.wait(0.05)
            _, a, t1 = self._answer
            self.state.update(asking=None, text="Feel the next one…")
        return a, t1 - t0

    def rest(self, seconds: float) -> None:
        """A break: the page shows it; it ends after ``seconds`` or when the participant presses continue.

        Parameters
        ----------
        seconds : float [s]
            Longest break (wall clock).
        """
        with self._lock:
            self._continue = False
            self.state.update(resting=True, text=f"Break: rest for up to {seconds:g} s, then press continue.")
            end = time.monotonic() + seconds
            while not self._continue and not self._stop and time.monotonic() < end:
                self._lock.wait(0.1)
            self.state.update(resting=False, text="")

    def progress(self, done: int, total: int) -> None:
        """Show the progress ("trial ``done`` of ``total``").

        Parameters
        ----------
        done, total : int
            Trials finished and the session's trials.
        """
        self.state["progress"] = f"trial {done} of {total}"

    # -- HTTP -----------------------------------------------------------------------------------------------------

    def _handler(self) -> type:
        page = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a: object) -> None:  # quiet: the run's terminal is the experimenter's
                pass

            def _ok(self) -> bool:
                q = parse_qs(urlparse(self.path).query)
                if not secrets.compare_digest(q.get("token", [""])[0], page.token):
                    self.send_error(403, "token required")
                    return False
                return True

            def _send(self, body: bytes, kind: str) -> None:
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                if not self._ok():
                    return
                path = urlparse(self.path).path
                if path == "/":
                    self._send(PAGE.encode(), "text/html; charset=utf-8")
                elif path == "/state":
                    self._send(json.dumps(page.state).encode(), "application/json")
                else:
                    self.send_error(404)

            def do_POST(self) -> None:  # noqa: N802
                if not self._ok():
                    return
                n = min(int(self.headers.get("Content-Length") or 0), 4096)
                try:
                    body = json.loads(self.rfile.read(n) or b"{}")
                except ValueError:
                    self.send_error(400, "bad JSON")
                    return
                path = urlparse(self.path).path
                with page._lock:
                    if path == "/beat":
                        page._beat = time.monotonic()
                    elif path == "/stop":
                        page._stop = True
                    elif path == "/continue":
                        page._continue = True
                    elif path == "/answer" and body.get("answer") in (-1, 1) and isinstance(body.get("trial"), int):
                        page._answer = (body["trial"], body["answer"], time.monotonic())
                    else:
                        self.send_error(404)
                        return
                    page._lock.notify_all()
                self._send(b"{}", "application/json")

        return Handler


def labels_for(cue: str) -> tuple[str, str]:
    """The two answers of a direction judgement on ``cue`` (the experimenter says which way is which).

    Parameters
    ----------
    cue : {"fx", "fy", "fz", "mz"}

    Returns
    -------
    (str, str)
        The labels of the answers −1 and +1.

    Raises
    ------
    StudyFileError
        Another cue.
    """
    if cue not in ("fx", "fy", "fz", "mz"):
        raise StudyFileError(f"no answer labels for cue {cue!r}")
    return {"mz": ("turn −", "turn +"), "fz": ("less", "more")}.get(cue, (f"−{cue[1]}", f"+{cue[1]}"))
