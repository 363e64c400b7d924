"""The studio's HTTP API and page (Starlette). JSON in, JSON out; every asset from ``static/``.

=========================  ====================================================================
``GET  /``                 the page
``GET  /api/files``        the rule sets, tests and states of the folder
``GET  /api/file?path=``   one file's text
``POST /api/file``         ``{"path", "text"}``: save a ``.norms`` file (backup, atomic write)
``POST /api/diagnostics``  ``{"path", "text", "quick"?}``: the engine's errors and lint findings
                           (quick: a syntax error's first only, ``"complete": false``)
``POST /api/format``       ``{"path", "text"}``: ``guardian norms fmt``'s layout of the text,
                           ``{"text", "changed"}`` (nothing saved); a text that does not parse
                           is 422 with its ``"diagnostics"``
``POST /api/solve``        ``{"path", "text", "state", "choose"?}``: per agent feasibility, LSS,
                           CASs, each action's verdict; the Pareto front and POSS (objectives).
                           ``state`` is a file of the folder or ``{"text": facts}`` written in
                           the page (also for explain and view)
``POST /api/explain``      ``{"path", "text", "state", "action"}``: its verdict and explanation
``GET  /api/views``        the views installed packages register (engine/studio/views.py)
``POST /api/view``         ``{"path", "text", "state", "view", "item"?}``: a view's picture of
                           the state, or what it shows for a clicked item
``POST /api/tests``        ``{"path", "text"}``: the rule set's scenario tests, pass or fail
``POST /api/diff``         ``{"path", "text"}``: the scenarios whose answers changed since the
                           saved previous version (``NAME.norms.bak``)
=========================  ====================================================================

Errors are ``{"error": message}`` with 403 (a path outside the folder), 404 (no such file),
404 also for a view no package registers, 413 (a body over ``max_body_bytes``), 422 (the engine refused the input or ran past the time
limit, or the body is not declared ``application/json``); a Host other than the loopback's is 400. The engine runs in worker threads, so a long solve never blocks the other requests.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Awaitable, Callable

from anyio import to_thread
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from engine.diagnostics import GuardianError
from engine.studio import scenario_panel, views
from engine.studio.workspace import Missing, NotFormatted, Refused, TooLarge, Workspace

STATIC = Path(__file__).with_name("static")
DEFAULT_MAX_BODY_BYTES = 1_000_000  # the engine's rule-file bound: no larger text is worth sending
DEFAULT_SOLVE_SECONDS = 10.0  # a page that waits longer is a page that looks broken
ALLOWED_HOSTS = ["127.0.0.1", "localhost", "testserver"]  # "testserver": the name Starlette's TestClient sends


def create_app(workspace: Workspace, max_body_bytes: int = DEFAULT_MAX_BODY_BYTES,
               solve_seconds: float = DEFAULT_SOLVE_SECONDS) -> Starlette:
    async def files(request: Request) -> Response:
        return JSONResponse(await to_thread.run_sync(workspace.files))

    async def read_file(request: Request) -> Response:
        path = request.query_params.get("path")
        return JSONResponse({"path": path, "text": await to_thread.run_sync(workspace.read, path)})

    async def save_file(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(workspace.save, body.get("path"), _text(body)))

    async def diagnostics(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(workspace.diagnostics, body.get("path"), _text(body),
                                                     body.get("quick") is True))

    async def format_text(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(workspace.format, body.get("path"), _text(body)))

    async def solve(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        answer = await to_thread.run_sync(workspace.solve, body.get("path"), _text(body), body.get("state"),
                                          solve_seconds, body.get("choose"))
        return JSONResponse(answer)

    async def explain(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(workspace.explain, body.get("path"), _text(body),
                                                     body.get("state"), body.get("action"), solve_seconds))

    async def list_views(request: Request) -> Response:
        return JSONResponse({"views": await to_thread.run_sync(views.available)})

    async def view(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(workspace.view, body.get("path"), _text(body), body.get("state"),
                                                     body.get("view"), body.get("item"), solve_seconds))

    async def tests(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(scenario_panel.run_tests, workspace, body.get("path"),
                                                     _text(body), solve_seconds))

    async def diff(request: Request) -> Response:
        body = await _json_body(request, max_body_bytes)
        return JSONResponse(await to_thread.run_sync(scenario_panel.diff_against_backup, workspace,
                                                     body.get("path"), _text(body), solve_seconds))

    async def page(request: Request) -> Response:
        return FileResponse(STATIC / "index.html")

    routes = [
        Route("/", page),
        Route("/api/files", _guarded(files)),
        Route("/api/file", _guarded(read_file), methods=["GET"]),
        Route("/api/file", _guarded(save_file), methods=["POST"]),
        Route("/api/diagnostics", _guarded(diagnostics), methods=["POST"]),
        Route("/api/format", _guarded(format_text), methods=["POST"]),
        Route("/api/solve", _guarded(solve), methods=["POST"]),
        Route("/api/explain", _guarded(explain), methods=["POST"]),
        Route("/api/views", _guarded(list_views)),
        Route("/api/view", _guarded(view), methods=["POST"]),
        Route("/api/tests", _guarded(tests), methods=["POST"]),
        Route("/api/diff", _guarded(diff), methods=["POST"]),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    # Another site's page in the user's browser must not reach the studio: a host name other than
    # the loopback's (DNS rebinding) is refused, and so is a body that is not declared JSON (a
    # form or text/plain post needs no CORS preflight; application/json does, and none is answered).
    return Starlette(routes=routes, middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=ALLOWED_HOSTS)])


def _guarded(endpoint: Callable[[Request], Awaitable[Response]]) -> Callable[[Request], Awaitable[Response]]:
    """The endpoint with the engine's and the workspace's errors turned into JSON answers."""
    async def guarded(request: Request) -> Response:
        try:
            return await endpoint(request)
        except Refused as err:
            return _error(403, err)
        except (Missing, views.UnknownView) as err:
            return _error(404, err)
        except TooLarge as err:
            return _error(413, err)
        except NotFormatted as err:
            return JSONResponse({"error": str(err), "kind": type(err).__name__, "diagnostics": err.diagnostics},
                                status_code=422)
        except GuardianError as err:  # a rule set or state the engine refused, a time limit reached
            return _error(422, err)
    return guarded


def _error(status: int, err: Exception) -> JSONResponse:
    return JSONResponse({"error": str(err), "kind": type(err).__name__}, status_code=status)


async def _json_body(request: Request, limit: int) -> dict[str, Any]:
    """The request's JSON object, read in chunks and refused (413) past ``limit`` bytes, whatever
    its Content-Length says."""
    if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
        raise BadRequest("the request body must be sent as application/json")
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise TooLarge(f"a request body of {int(declared):,} bytes is over the limit of {limit:,}")
    received = bytearray()
    async for chunk in request.stream():
        received += chunk
        if len(received) > limit:
            raise TooLarge(f"a request body over the limit of {limit:,} bytes")
    try:
        body = json.loads(received.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise BadRequest(f"the request body is not JSON: {err}") from None
    if not isinstance(body, dict):
        raise BadRequest("the request body must be a JSON object")
    return body


class BadRequest(GuardianError):
    pass


def _text(body: dict[str, Any]) -> str:
    text = body.get("text")
    if not isinstance(text, str):
        raise BadRequest('the request needs "text": the rule set as a string')
    return text
