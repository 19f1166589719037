"""``toponav serve``: the browser app (draw or upload a map, name places, watch the robot).

::

    toponav serve [--host 127.0.0.1] [--port 8000] [--max-runs 2]

Needs the ``web`` extra (``pip install 'toponav[web]'``). Binds to loopback unless ``--host``
says otherwise: the app has no accounts, so anyone who reaches the port can use it.
"""

from __future__ import annotations

import ipaddress
from typing import Annotated

import typer

from toponav.cli.consoles import make_console
from toponav.core.errors import ConfigError, ToponavError

console = make_console()


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def serve_cmd(
    host: Annotated[
        str, typer.Option(help="Address to listen on (loopback by default; 0.0.0.0 for every one).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port (0: any free one).")] = 8000,
    max_runs: Annotated[int, typer.Option("--max-runs", help="Runs at once, server-wide (one per browser tab).")] = 2,
) -> None:
    """Serve the browser app: maps (bundled, floor plan, sketch photo, drawn), places, live runs, results."""
    if not 0 <= port <= 65535:
        raise ConfigError(f"--port: expected 0..65535, got {port}")
    if max_runs < 1:
        raise ConfigError(f"--max-runs: expected >= 1, got {max_runs}")
    try:
        import uvicorn

        from toponav.web.app import create_app
    except ImportError as err:
        raise ToponavError(f"serve: needs the web extra ({err.name} is missing); install it with: "
                           "pip install 'toponav[web]'") from None  # fmt: skip
    if not _loopback(host):
        console.print(f"[yellow]warning[/yellow]: listening on {host}: anyone who reaches this port can use the app")
    console.print(f"toponav app: http://{host if ':' not in host else f'[{host}]'}:{port}/  (API: /docs; Ctrl-C stops)",
                  markup=False, highlight=False)  # fmt: skip
    uvicorn.run(create_app(max_runs=max_runs), host=host, port=port, log_level="warning")
