"""``guardian studio [FOLDER_OR_FILE] [--port 8737] [--open]``: serve the studio on 127.0.0.1."""

from __future__ import annotations

import argparse
import socket
import threading
import webbrowser

from engine.diagnostics import RequestError

HOST = "127.0.0.1"  # never another interface: the studio reads and writes the folder's files
DEFAULT_PORT = 8737


def register(sub: argparse._SubParsersAction) -> None:
    studio = sub.add_parser("studio", help="serve a local page to edit a rule set, see its diagnostics and "
                            "solve states", description="serve the studio on 127.0.0.1: edit a rule set, see its diagnostics, solve states")
    studio.add_argument("target", nargs="?", default=".", metavar="FOLDER_OR_FILE",
                        help="the folder served (a file: its folder, with the file open); default: here")
    studio.add_argument("--port", type=_port, default=DEFAULT_PORT, help="port on 127.0.0.1 (default %(default)s)")
    studio.add_argument("--open", action="store_true", help="open the page in the default browser")
    studio.set_defaults(run=run)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 1..65535, got {port}")
    return port


def run(args: argparse.Namespace) -> int:
    import uvicorn  # the studio extra: imported only when the command runs

    from engine.studio.app import create_app
    from engine.studio.workspace import Workspace

    workspace = Workspace.open(args.target)
    listening = _listen(args.port)  # bound before printing the address: a port in use is a clear error
    url = f"http://{HOST}:{args.port}/"
    if workspace.start_file:
        url += f"#{workspace.start_file}"
    print(f"guardian studio: serving {workspace.root} at {url} (Ctrl-C stops it)", flush=True)
    if args.open:  # once the server listens, not before
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    server = uvicorn.Server(uvicorn.Config(create_app(workspace), log_level="warning"))
    server.run(sockets=[listening])
    return 0


def _listen(port: int) -> socket.socket:
    listening = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listening.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listening.bind((HOST, port))
    except OSError as err:
        listening.close()
        raise RequestError(f"cannot serve on {HOST}:{port}: {err.strerror or err}") from None
    listening.listen(128)
    return listening
