"""The ``scara app`` sub-command: ``scara app [--port P] [--no-browser] [--address A]``.

:func:`add_app_parser` registers it on ``scara``'s sub-parsers; :func:`cmd_app` runs it; both
are importable without Panel. The server listens on 127.0.0.1 (this machine only) unless
``--address`` names another interface, which prints a warning: anyone who can reach that address
can then use the page (and this machine's CPU).
"""

from __future__ import annotations

import argparse
import importlib.util
import ipaddress
import socket
import sys
from typing import Any

__all__ = ["DEFAULT_ADDRESS", "DEFAULT_PORT", "add_app_parser", "cmd_app", "exposure_warning", "free_port",
           "require_panel", "serve"]

DEFAULT_ADDRESS = "127.0.0.1"
DEFAULT_PORT = 5006
_NEEDED = ("panel", "bokeh")


def require_panel() -> None:
    """Raise ``ValueError`` (one line, for ``scara: error:``) if the ``[app]`` extra is missing."""
    missing = [m for m in _NEEDED if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(f"scara app needs {', '.join(missing)}: pip install 'scara-control[app]'")


def _is_loopback(address: str) -> bool:
    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False


def exposure_warning(address: str, port: int) -> str | None:
    """The warning for a server reachable from other machines, or None on a loopback address."""
    if _is_loopback(address):
        return None
    return (f"scara: warning: serving on {address}:{port}, reachable from other machines: anyone who can reach it "
            "can run simulations on this machine; there is no authentication")


def free_port(address: str = DEFAULT_ADDRESS) -> int:
    """A TCP port free on ``address`` now (the OS's choice)."""
    with socket.socket(socket.AF_INET6 if ":" in address else socket.AF_INET) as s:
        s.bind((address, 0))
        return int(s.getsockname()[1])


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0..65535 (0: any free port), got {text!r}")
    return v


def _warm_up() -> None:
    """Run the default page's simulation once, so the first page opens without compiling."""
    from scara_control.app.run import simulate_state
    from scara_control.app.state import AppState

    simulate_state(AppState())


def serve(*, port: int = DEFAULT_PORT, address: str = DEFAULT_ADDRESS, show: bool = True, threaded: bool = False,
          warm_up: bool = True, quiet: bool = False) -> Any:
    """Serve the page; blocks until interrupted (or, with ``threaded``, returns the server thread,
    which ``.stop()`` ends). ``port=0`` picks a free port."""
    require_panel()
    if port == 0:
        port = free_port(address)
    warning = exposure_warning(address, port)
    if warning:
        sys.stderr.write(warning + "\n")
    if warm_up:
        if not quiet:
            print("scara app: preparing the simulator (the first start on a machine compiles it)...", flush=True)
        _warm_up()
    import panel as pn

    from scara_control.app.view import build

    host = f"[{address}]" if ":" in address else address
    origins = [f"{host}:{port}"] + ([f"localhost:{port}"] if _is_loopback(address) else [])
    if address in ("0.0.0.0", "::"):
        origins = ["*"]  # any interface: the clients' Host header is not known in advance
    if not quiet:
        print(f"scara app: http://{'localhost' if _is_loopback(address) else host}:{port}/  (Ctrl+C stops it)",
              flush=True)
    return pn.serve({"/": build}, port=port, address=address, websocket_origin=origins, show=show,
                    threaded=threaded, title="scara app", print_url=False)


def cmd_app(args: argparse.Namespace) -> int:
    """Serve the interactive page until interrupted."""
    serve(port=args.port, address=args.address, show=not args.no_browser)
    return 0


def add_app_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``scara app`` on the ``add_subparsers()`` object of the ``scara`` parser."""
    p = subparsers.add_parser(
        "app", help="interactive page: tune a controller and watch it work (needs the [app] extra)",
        description="Serve a page (Panel) with every setting of an experiment, its plots, metrics and the arm "
                    "moving; download its config (TOML, runnable by 'scara simulate') and result (npz).")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, help="TCP port (default: %(default)s; 0: any free)")
    p.add_argument("--address", default=DEFAULT_ADDRESS,
                   help="interface to listen on (default: %(default)s, this machine only); another address "
                        "exposes the page to the network (a warning is printed)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=cmd_app)
    return p
