"""``scara app``: an interactive page to tune a controller and watch it work (Panel + Bokeh).

* :func:`build` returns the page as a Panel object, for a notebook (``build()`` in a cell, after
  ``pn.extension()``) or for ``pn.serve(build)``;
* :func:`serve` runs the page's server (what ``scara app`` does): loopback only unless an
  address is given;
* :mod:`.state` (widget values -> raw config dict -> :class:`Experiment`) and :mod:`.run`
  (simulate, measure, prepare the plots) are the model, testable without a browser;
  :mod:`.view` is the Panel page; :mod:`.worker` the debounced re-simulation thread;
  :mod:`.command` the ``scara app`` sub-command.

Importing this package does not import Panel: :func:`build` and :func:`serve` do, so ``scara``'s
other commands start without it. Install the dependencies with ``pip install 'scara-control[app]'``.
"""

from __future__ import annotations

from typing import Any

from scara_control.app.command import DEFAULT_ADDRESS, DEFAULT_PORT, add_app_parser, cmd_app, serve

__all__ = ["DEFAULT_ADDRESS", "DEFAULT_PORT", "add_app_parser", "build", "cmd_app", "serve"]


def build(state: Any = None, **kwargs: Any) -> Any:
    """The page as a Panel object (see :func:`scara_control.app.view.build`)."""
    from scara_control.app.command import require_panel

    require_panel()
    from scara_control.app.view import build as _build

    return _build(state, **kwargs)
