"""The review page's web side: a Flask app over a :class:`BrowserJudge`, served by werkzeug in a thread.

Flask comes with mlflow, answers from plain threads (the judge is lock-based) and stops promptly. What
guards the page, since any other web page open in the same browser can send requests to 127.0.0.1:

* every request carries the run's token, in the ``token`` query parameter (page, scripts, images) or the
  ``X-Magaisil-Token`` header, compared in constant time;
* a state-changing request is a POST with the token in that header and a JSON body: another origin can only
  send either after a CORS preflight, which this app never grants;
* requests whose ``Origin`` is not this server's, or whose ``Sec-Fetch-Site`` is not same-origin, are refused,
  and so is a ``Host`` other than a loopback name while bound to loopback (DNS rebinding);
* responses forbid framing, sniffing, caching and referrers, and the page loads nothing from elsewhere.
"""

from __future__ import annotations

import html
import ipaddress
import json
import logging
import secrets
import socket
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from flask import Flask, Response, jsonify, request, send_file
from werkzeug.exceptions import HTTPException
from werkzeug.serving import WSGIRequestHandler, get_sockaddr, make_server, select_address_family

from magaisil.judges.keys import CHOICES, KEYS

if TYPE_CHECKING:
    from magaisil.judges.browser.judge import BrowserJudge

log = logging.getLogger(__name__)

TOKEN_HEADER = "X-Magaisil-Token"
STATIC_DIR = Path(__file__).with_name("static")
ASSETS = {"app.js": "text/javascript", "style.css": "text/css", "favicon.svg": "image/svg+xml"}
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Resource-Policy": "same-origin",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cache-Control": "no-store",
}


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only, so that nothing else on the network can connect."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _error(status: int, error: str, message: str) -> tuple[Response, int]:
    return jsonify({"error": error, "message": message}), status


def create_app(judge: BrowserJudge) -> Flask:
    """The page, its assets and its JSON API for one judge; ``judge.token`` guards all of it."""
    app = Flask(__name__, static_folder=None)
    app.config["MAX_CONTENT_LENGTH"] = 16 * 1024
    app.json.sort_keys = False  # type: ignore[attr-defined]  # agents and groups keep training's order
    check_host = is_loopback(judge.host)
    index_html = (
        (STATIC_DIR / "index.html")
        .read_text(encoding="utf-8")
        .replace("__TOKEN__", judge.token)
        .replace("__KEYS__", html.escape(json.dumps(KEYS), quote=True))  # the console's keys, one set
    )

    def refusal() -> tuple[Response, int] | None:
        """Why this request may not be served, or None."""
        if judge.closed:
            response, status = _error(503, "closed", "Training has ended; this page no longer changes.")
            response.headers["Connection"] = "close"  # end keep-alive connections the stopped server left
            return response, status
        given = request.headers.get(TOKEN_HEADER)
        if request.method != "POST" and given is None:
            given = request.args.get("token")
        if given is None:
            where = "the X-Magaisil-Token header" if request.method == "POST" else "?token= or the header"
            return _error(401, "no_token", f"This page needs the token printed by training ({where}).")
        if not secrets.compare_digest(given.encode(), judge.token.encode()):
            return _error(401, "bad_token", "Wrong token: open the address printed by the training process.")
        host = urlsplit("//" + request.host).hostname or ""
        if check_host and host not in LOOPBACK_NAMES and not is_loopback(host):
            return _error(403, "bad_host", f"Host {request.host!r} is not this machine's loopback name.")
        origin = request.headers.get("Origin")
        if origin is not None and urlsplit(origin).netloc.lower() != request.host.lower():
            return _error(403, "cross_origin", f"Requests from {origin!r} are not accepted.")
        site = request.headers.get("Sec-Fetch-Site")
        navigation = request.method == "GET" and request.path == "/"  # e.g. a link clicked in a chat
        allowed_sites = {"same-origin"} if request.method == "POST" else {"same-origin", "none"}
        if site is not None and not navigation and site not in allowed_sites:
            return _error(
                403, "cross_site", f"Cross-site requests (Sec-Fetch-Site: {site}) are not accepted."
            )
        if request.method == "POST" and request.mimetype != "application/json":
            return _error(415, "not_json", "State-changing requests must be application/json.")
        return None

    @app.before_request
    def guard() -> Any:
        return refusal()

    @app.after_request
    def harden(response: Response) -> Response:
        for name, value in SECURITY_HEADERS.items():
            response.headers.setdefault(name, value)
        return response

    @app.errorhandler(HTTPException)
    def http_error(err: HTTPException) -> tuple[Response, int]:
        return _error(err.code or 500, err.name.lower().replace(" ", "_"), err.description or err.name)

    @app.get("/", provide_automatic_options=False)
    def index() -> Response:
        return Response(index_html, mimetype="text/html")

    @app.get("/static/<name>", provide_automatic_options=False)
    def asset(name: str) -> Any:
        if name not in ASSETS:
            return _error(404, "not_found", f"No asset {name!r}.")
        return send_file(STATIC_DIR / name, mimetype=ASSETS[name], max_age=0)

    @app.get("/api/state", provide_automatic_options=False)
    def state() -> Response:
        return jsonify(judge.snapshot())

    @app.get("/api/plot/<int:offer_id>", provide_automatic_options=False)
    def plot(offer_id: int) -> Any:
        path = judge.plot_file(offer_id)
        if path is None:
            return _error(404, "no_plot", f"No plot of offer {offer_id} on screen or waiting.")
        return send_file(path, mimetype="image/png", max_age=0)

    @app.get("/api/curve.png", provide_automatic_options=False)
    def curve() -> Any:
        if not judge.show_returns:
            return _error(404, "hidden", "The learning curve is shown only with trainer.show_returns=true.")
        png = judge.curve_png()
        if png is None:
            return _error(404, "no_curve", "No learning curve yet: training has not reported an episode.")
        return Response(png, mimetype="image/png")

    @app.post("/api/decide", provide_automatic_options=False)
    def decide() -> Any:
        body = request.get_json(silent=True)
        if not isinstance(body, dict):
            return _error(400, "bad_body", 'Expected a JSON object {"offer_id": int, "decision": ...}.')
        offer_id, choice = body.get("offer_id"), body.get("decision")
        if not isinstance(offer_id, int) or isinstance(offer_id, bool):
            return _error(400, "bad_offer_id", "offer_id must be an integer.")
        if choice not in CHOICES:
            return _error(400, "bad_decision", f"decision must be one of {', '.join(CHOICES)}.")
        status, payload = judge.decide(offer_id, choice)
        return jsonify(payload), status

    return app


class _QuietHandler(WSGIRequestHandler):
    """No access log: the page polls every second, and each line would carry the token."""

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        pass

    def log(self, type: str, message: str, *args: Any) -> None:
        log.debug("review server %s: " + message, type, *args)


class ReviewServer:
    """A threaded werkzeug server on ``host:port`` (0: a free port) running ``app`` in a daemon thread."""

    def __init__(self, app: Flask, host: str, port: int) -> None:
        family = select_address_family(host, port)
        try:  # bound here so that a busy port raises instead of werkzeug's sys.exit
            sock = socket.create_server(get_sockaddr(host, port, family), family=family)
        except OSError as err:
            raise OSError(err.errno, f"review page: cannot listen on {host}:{port}: {err.strerror}") from err
        try:
            self._server = make_server(
                host, port, app, threaded=True, request_handler=_QuietHandler, fd=sock.fileno()
            )
        finally:
            sock.close()  # the server holds its own duplicate
        self.port: int = self._server.port
        self._thread = threading.Thread(
            target=self._server.serve_forever,
            kwargs={"poll_interval": 0.2},
            name="magaisil-review-server",
            daemon=True,
        )
        self._started = False

    def start(self) -> None:
        self._thread.start()
        self._started = True

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop accepting connections and close the socket; idle keep-alive threads are daemons."""
        if self._started:
            self._server.shutdown()
            self._thread.join(timeout_s)
        self._server.server_close()
