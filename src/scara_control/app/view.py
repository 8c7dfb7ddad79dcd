"""The Panel page of ``scara app``: widgets bound to an :class:`~scara_control.app.state.AppState`,
Bokeh plots fed by :mod:`scara_control.app.run`, a debounced worker thread in between.

Flow of a change: a widget writes its value into the page's state and submits a copy to the
:class:`~scara_control.app.worker.DebouncedWorker`; 60 ms (:data:`DEBOUNCE_S`) after the last change the worker
builds the experiment through the config layer (a ``ConfigError`` is shown, as one line, beside
the widgets its key path names, and the last good plots stay), updates the fuzzy membership plot,
simulates, computes the metrics and decimates the series, then hands the new data to the
session's event loop (``add_next_tick_callback``), which writes it into the plots' data sources.

Every plot is a Bokeh figure in a ``pn.pane.Bokeh``; the page's Bokeh models carry ``name`` tags
(``src-e-q1``, ``src-pin-u-d3``, ``arm-top``, ...) and the HTML panes ``data-*`` attributes, so
the real-browser tests read what the page shows.
"""

from __future__ import annotations

import html
import io
import math
import re
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import panel as pn
import tomli_w
from bokeh.models import ColumnDataSource, Range1d
from bokeh.plotting import figure

from scara_control.app import state as S
from scara_control.app.run import (
    SHOWN_METRICS,
    AppRun,
    animation_indices,
    arm_frames,
    metric_rows,
    minmax_decimate,
    simulate_state,
)
from scara_control.app.worker import DebouncedWorker
from scara_control.control.fuzzy import DEFUZZIFIERS, LABELS
from scara_control.experiments.config import ConfigError, Experiment
from scara_control.model.params import JOINT_NAMES, JOINT_UNITS

__all__ = ["AppView", "build", "DEBOUNCE_S", "SIGNALS"]

DEBOUNCE_S = 0.06
"""Seconds without a change before the page re-simulates."""
N_DISPLAY = 600
"""Points per plotted series (min/max decimation: 300 buckets, 1.5 per pixel of a plot's ~190 px
wide frame); sent as float32, ample for a screen and half the bytes."""
SIGNALS = (("e", "|e|"), ("u", "u"), ("s", "s"), ("k", "k"))
"""Rows of the signal grid: |e| on a log axis, the torque, the sliding variable, the reaching gain
(k_fuz for FSMC, K for the other sliding-mode laws)."""
_FORCE = ("N m", "N m", "N", "N m")
_METRICS_HEIGHT = {False: 160, True: 300}
"""Height of the metrics table in px, without and with a pinned run."""
_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
_PIN_COLOR = "#ff7f0e"
_MF_COLORS = ("#440154", "#3b528b", "#21918c", "#5ec962", "#c8a400")
_BUSY = '<span class="scara-busy" data-busy="1"><span class="spin"></span> simulating</span>'
_IDLE = '<span class="scara-busy" data-busy="0"></span>'
_CSS = """
.scara-busy .spin { display: inline-block; width: 12px; height: 12px; border: 3px solid #ccc;
  border-top-color: #1f77b4; border-radius: 50%; animation: scara-spin 0.8s linear infinite; vertical-align: middle; }
@keyframes scara-spin { to { transform: rotate(360deg); } }
.scara-error { color: #b00020; font-family: monospace; font-size: 12px; white-space: pre-wrap; margin: 0 0 4px 0; }
table.scara-metrics { border-collapse: collapse; font-size: 12px; }
table.scara-metrics td, table.scara-metrics th { border-bottom: 1px solid #ddd; padding: 1px 6px; text-align: right;
  white-space: nowrap; }
table.scara-metrics tr.pinned td { font-size: 11px; }
table.scara-metrics td.label, table.scara-metrics th.label { text-align: left; }
table.scara-metrics tr.pinned td { color: #b35900; }
.badge { display: inline-block; padding: 3px 10px; border-radius: 10px; color: white; font-weight: bold; }
.badge-chattering { background: #c62828; } .badge-some { background: #ef8f00; }
.badge-smooth { background: #2e7d32; } .badge-n\\/a { background: #777; }
"""


def _widget(cls: type, label: str, **kw: Any) -> Any:
    """``cls(label=..., color=...)`` on Panel >= 1.9, ``cls(name=..., button_type=...)`` before."""
    kw["label" if "label" in cls.param else "name"] = label
    if "button_type" in kw and "color" in cls.param:
        kw["color"] = kw.pop("button_type")
    return cls(**kw)


def _units(signal: str, j: int) -> str:
    u = JOINT_UNITS[j]
    return {"e": u, "u": _FORCE[j], "s": f"{u}/s", "k": "1/s"}[signal]


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "n/a" if math.isnan(v) else "inf"
    return f"{v:.4g}"


def _key_path(message: str) -> str | None:
    """The key path of a ConfigError message ``"scara-app.toml: controllers[0].Q: Q[1] must ..."``."""
    prefix = f"{S.SOURCE}: "
    if not message.startswith(prefix):
        return None
    m = re.match(r"([A-Za-z_][\w\-]*(?:\[\d+\])*(?:\.[A-Za-z_][\w\-]*(?:\[\d+\])*)*): ", message[len(prefix):])
    return m.group(1) if m else None


class _ErrorLine:
    """The one-line message shown under a group of widgets."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.pane = pn.pane.HTML("", css_classes=["scara-error-line"], margin=(0, 5), sizing_mode="stretch_width",
                                 visible=False)

    def show(self, text: str) -> None:
        self.pane.object = (f'<div class="scara-error" data-path="{html.escape(self.path)}">'
                            f"{html.escape(text)}</div>")
        self.pane.visible = True

    def clear(self) -> None:
        if self.pane.visible:
            self.pane.object = ""
            self.pane.visible = False


class AppView:
    """One session's page. ``AppView().layout`` is the Panel object; :func:`build` makes one.

    Parameters
    ----------
    state : AppState, optional
        Initial widget values (default: the thesis FSMC, started off the reference).
    delay : float
        Debounce time of the re-simulation, s.
    """

    def __init__(self, state: S.AppState | None = None, *, delay: float = DEBOUNCE_S) -> None:
        pn.extension(raw_css=[_CSS])
        self.state = (state or S.AppState()).copy()
        self.doc = pn.state.curdoc
        self.current: AppRun | None = None
        self.pinned: AppRun | None = None
        self.runs = 0
        self._suspend = 0
        self._submitted = 0
        self._shown = 0
        self._last_group: str | None = None
        self._errors: dict[str, _ErrorLine] = {}
        self._frames: dict[str, np.ndarray] = {}
        self._pin_frames: dict[str, np.ndarray] = {}

        self._make_plots()
        self._make_controls()
        self._make_outputs()
        self.layout = self._make_layout()
        self.worker = DebouncedWorker(self._compute, self._finished, delay=delay, on_start=self._started)
        if self.doc is not None and self.doc.session_context is not None:
            # (not waiting for a running simulation: this runs on the server's event loop)
            self.doc.on_session_destroyed(lambda _ctx: self.worker.close(wait=False))
        self._submit()

    # ================================================================== widgets
    def _error_line(self, path: str) -> _ErrorLine:
        line = _ErrorLine(path)
        self._errors[path] = line
        return line

    def _changed(self, group: str) -> None:
        if self._suspend:
            return
        self._last_group = group
        self._submit()

    def _submit(self) -> None:
        """Hand a copy of the state to the worker, numbered: the page is busy until the newest
        number has been shown (callbacks may run out of order before the page connects)."""
        self._submitted += 1
        self.worker.submit((self._submitted, self.state.copy()))
        self._refresh_busy()

    def _bind(self, widget: Any, setter: Callable[[Any], None], group: str) -> Any:
        def on_change(event: Any) -> None:
            if self._suspend:
                return
            setter(event.new)
            self._changed(group)

        widget.param.watch(on_change, "value")
        return widget

    def _number(self, label: str, value: float, setter: Callable[[float], None], group: str, *,
                width: int = 90, css: str | None = None) -> Any:
        w = _widget(pn.widgets.FloatInput, label, value=value, width=width, margin=(2, 3),
                    css_classes=[css or _css_name(group)])
        # The browser sends "-1" as an integer: store floats, as the config's own numbers are.
        return self._bind(w, lambda v: setter(None if v is None else float(v)), group)

    def _vector(self, label: str, path: str, getter: Callable[[], Any], setter: Callable[[tuple], None],
                *, names: tuple[str, ...] = JOINT_NAMES) -> tuple[Any, list[Any]]:
        """A row of 4 inputs (one per joint) with its error line below; returns (column, inputs)."""
        inputs = []
        for j in range(len(names)):
            def set_j(v: Any, j: int = j) -> None:
                new = list(getter())
                new[j] = v
                setter(tuple(new))

            inputs.append(self._number(f"{label} {names[j]}", float(getter()[j]), set_j, path, width=82,
                                       css=f"{_css_name(path)}-{j}"))
        col = pn.Column(pn.Row(*inputs, margin=0), self._error_line(path).pane, margin=0)
        return col, inputs

    def _scalar(self, label: str, path: str, getter: Callable[[], Any], setter: Callable[[Any], None],
                width: int = 110) -> tuple[Any, Any]:
        w = self._number(label, float(getter()), setter, path, width=width)
        return pn.Column(w, self._error_line(path).pane, margin=0), w

    def _make_controls(self) -> None:
        st = self.state
        c = "controllers[0]"

        # --- robot and plant
        self.w_robot_preset = _widget(pn.widgets.Select, "robot preset", options=list(S.ROBOT_PRESETS),
                                      value=st.robot_preset, width=120)
        self.w_plant = _widget(pn.widgets.Select, "plant model", options=list(S.PLANT_MODELS), value=st.plant,
                               width=120)
        self._bind(self.w_plant, lambda v: setattr(self.state, "plant", v), "plant")
        self.w_robot_preset.param.watch(self._on_robot_preset, "value")
        payload, self.w_payload = self._scalar("payload [kg]", "robot.payload", lambda: self.state.payload,
                                               lambda v: setattr(self.state, "payload", v))
        self.robot_box = pn.Column(margin=0)
        self._fill_robot_box()
        self.card_robot = pn.Card(
            pn.Row(self.w_robot_preset, self.w_plant, margin=0), self._error_line("plant").pane, payload,
            pn.Card(self.robot_box, title="robot parameters (override the preset)", collapsed=True, margin=(2, 0)),
            self._error_line("robot").pane, title="Robot and plant", margin=(4, 0))

        # --- controller type, preset, options
        self.w_type = _widget(pn.widgets.Select, "controller", options=list(S.CONTROLLER_TYPES), value=st.controller,
                              width=120, css_classes=["w-controller-type"])
        self.w_preset = _widget(pn.widgets.Select, "preset", options=self._preset_options(st.controller),
                                value=st.preset or "none", width=120, css_classes=["w-controller-preset"])
        self.w_type.param.watch(self._on_type, "value")
        self.w_preset.param.watch(self._on_type, "value")
        self.w_surface = _widget(pn.widgets.Select, "surface", options=list(S.SURFACES), width=80)
        self.w_shape = _widget(pn.widgets.Select, "boundary shape", options=list(S.SHAPES), width=100)
        for w, key in ((self.w_surface, "surface"), (self.w_shape, "shape")):
            self._bind(w, lambda v, key=key: self.state.options.__setitem__(key, v), f"{c}.{key}")
        self.gains_box = pn.Column(margin=0)
        self.card_controller = pn.Card(
            pn.Row(self.w_type, self.w_preset, margin=0), self._error_line(c).pane,
            pn.Row(self.w_surface, self.w_shape, margin=0), self._error_line(f"{c}.surface").pane,
            self.gains_box, title="Controller and gains", margin=(4, 0))

        # --- fuzzy schedule
        self.w_auto_clamp = _widget(pn.widgets.Checkbox, "K1, K2 follow N (0.02 N, N)", value=st.fuzzy_auto_clamp)
        self._bind(self.w_auto_clamp, self._set_auto_clamp, f"{c}.fuzzy")
        self.w_defuzz = _widget(pn.widgets.Select, "defuzzifier", options=list(DEFUZZIFIERS),
                                value=st.fuzzy["defuzzifier"], width=160)
        self._bind(self.w_defuzz, lambda v: self.state.fuzzy.__setitem__("defuzzifier", v), f"{c}.fuzzy.defuzzifier")
        self.fuzzy_inputs: dict[str, list[Any]] = {}
        rows = []
        for key, label in (("N", "N"), ("s_max", "s_max"), ("K1", "K1"), ("K2", "K2")):
            col, inputs = self._vector(label, f"{c}.fuzzy.{key}", lambda key=key: self.state.fuzzy[key],
                                       lambda v, key=key: self.state.fuzzy.__setitem__(key, v))
            self.fuzzy_inputs[key] = inputs
            rows.append(pn.pane.HTML(f"<b>{label}</b> {_FUZZY_HELP[key]}", margin=(2, 5)))
            rows.append(col)
        self._sync_clamp_widgets()
        self.card_fuzzy = pn.Card(*rows, self.w_auto_clamp, self.w_defuzz, self._error_line(f"{c}.fuzzy").pane,
                                  self.w_mf_joint, pn.pane.Bokeh(self.mf_fig, margin=0),
                                  pn.pane.Bokeh(self.kf_fig, margin=0), title="Fuzzy gain schedule (FSMC)",
                                  margin=(4, 0))

        # --- the controller's own model
        self.w_model = _widget(pn.widgets.Select, "controller's model", options=list(S.MODEL_CHOICES), value=st.model,
                               width=130)
        self._bind(self.w_model, lambda v: setattr(self.state, "model", v), f"{c}.model")
        self.w_gravity = _widget(pn.widgets.Checkbox, "compensate gravity", css_classes=["w-gravity"])
        self.w_coriolis = _widget(pn.widgets.Checkbox, "compensate Coriolis")
        self._bind(self.w_gravity, lambda v: self.state.options.__setitem__("gravity", v), f"{c}.gravity")
        self._bind(self.w_coriolis, lambda v: self.state.options.__setitem__("coriolis", v), f"{c}.coriolis")
        self.w_knows_payload = _widget(pn.widgets.Checkbox, "the model knows the payload", value=st.model_knows_payload)
        self._bind(self.w_knows_payload, lambda v: setattr(self.state, "model_knows_payload", v), f"{c}.model_robot")
        err_inputs = []
        for name in S.MODEL_ERROR_PARAMETERS:
            err_inputs.append(self._number(name, float(st.model_error.get(name, 0.0)),
                                           lambda v, name=name: self.state.model_error.__setitem__(name, v),
                                           f"{c}.model_error", width=82, css=f"w-model-error-{name}"))
        self.card_model = pn.Card(
            self.w_model, pn.Row(self.w_gravity, self.w_coriolis, margin=0), self.w_knows_payload,
            pn.pane.HTML("relative error of the model's parameters (0.2: 20 % high)", margin=(2, 5)),
            pn.Row(*err_inputs[:4], margin=0), pn.Row(*err_inputs[4:], margin=0),
            self._error_line(f"{c}.model_error").pane, self._error_line(f"{c}.model_robot").pane,
            self._error_line(f"{c}.model").pane, title="The controller's own model", margin=(4, 0))

        # --- scenario and simulation
        self.w_reference = _widget(pn.widgets.Select, "reference", options=list(S.REFERENCE_TYPES), value=st.reference,
                                   width=150, css_classes=["w-reference-type"])
        self._bind(self.w_reference, self._set_reference, "reference")
        circle = st.circle
        self.circle_box = pn.Row(
            *(self._number(label, float(v), setter, "reference", width=70, css=f"w-circle-{key}")
              for key, label, v, setter in (
                ("x", "x [m]", circle["center"][0], lambda v: self._set_center(0, v)),
                ("y", "y [m]", circle["center"][1], lambda v: self._set_center(1, v)),
                ("radius", "radius [m]", circle["radius"], lambda v: self._set_circle("radius", v)),
                ("z", "z [m]", circle["z"], lambda v: self._set_circle("z", v)),
                ("period", "period [s]", circle["period"], lambda v: self._set_circle("period", v)))),
            margin=0, visible=st.reference == "cartesian-circle")
        self.w_start = _widget(pn.widgets.RadioButtonGroup, "start", options=list(S.START_MODES), value=st.start,
                               button_type="default")
        self._bind(self.w_start, lambda v: setattr(self.state, "start", v), "initial")
        sim = [self._scalar(label, f"simulation.{key}", lambda key=key: getattr(self.state, key),
                            lambda v, key=key: setattr(self.state, key, v), width=100)
               for key, label in (("t_final", "t_final [s]"), ("dt", "dt [s]"), ("control_dt", "control period [s]"))]
        self.w_t_final = sim[0][1]
        self.card_scenario = pn.Card(
            self.w_reference, self.circle_box, self._error_line("reference").pane,
            pn.pane.HTML("start", margin=(2, 5)), self.w_start, self._error_line("initial").pane,
            pn.Row(*(s[0] for s in sim), margin=0), self._error_line("simulation").pane,
            title="Scenario and simulation", margin=(4, 0))

        # --- perturbations
        p = "perturbations"
        self.w_dist = _widget(pn.widgets.Select, "disturbance", options=list(S.DISTURBANCE_KINDS), value=st.disturbance,
                              width=120)
        self._bind(self.w_dist, lambda v: setattr(self.state, "disturbance", v), f"{p}.disturbance")
        amp, _ = self._vector("amplitude", f"{p}.disturbance.amplitude", lambda: self.state.disturbance_amplitude,
                              lambda v: setattr(self.state, "disturbance_amplitude", v))
        freq, _ = self._scalar("frequency [Hz]", f"{p}.disturbance.frequency",
                               lambda: self.state.disturbance_frequency,
                               lambda v: setattr(self.state, "disturbance_frequency", v))
        t0, _ = self._scalar("from t0 [s]", f"{p}.disturbance.t0", lambda: self.state.disturbance_t0,
                             lambda v: setattr(self.state, "disturbance_t0", v))
        noise, _ = self._vector("q noise std", f"{p}.sensor.q_std", lambda: self.state.noise_q_std,
                                lambda v: setattr(self.state, "noise_q_std", v))
        self._tau = tuple(x if math.isfinite(x) else d for x, d in zip(st.tau_max, (200.0, 100.0, 200.0, 10.0),
                                                                          strict=True))
        self.w_saturate = _widget(pn.widgets.Checkbox, "saturate |u| at tau_max",
                                  value=not all(map(math.isinf, st.tau_max)))
        self._bind(self.w_saturate, lambda v: self._set_tau(), f"{p}.actuator.tau_max")
        tau, _ = self._vector("tau_max", f"{p}.actuator.tau_max", lambda: self._tau,
                              lambda v: self._set_tau(v))
        self.card_perturbations = pn.Card(
            self.w_dist, amp, pn.Row(freq, t0, margin=0), self._error_line(f"{p}.disturbance").pane,
            pn.pane.HTML("sensor noise (Gaussian, on q)", margin=(2, 5)), noise, self._error_line(f"{p}.sensor").pane,
            self.w_saturate, tau, self._error_line(p).pane,
            title="Perturbations", margin=(4, 0), collapsed=True)

        self._fill_gains()

    # ------------------------------------------------------------------ control callbacks
    def _fill_robot_box(self) -> None:
        base = S.robot_preset(self.state.robot_preset)
        self.state.robot = {k: getattr(base, k) for k in S.ROBOT_PARAMETERS}
        inputs = [self._number(k, float(getattr(base, k)), lambda v, k=k: self.state.robot.__setitem__(k, v),
                               f"robot.{k}", width=82, css=f"w-robot-{k}") for k in S.ROBOT_PARAMETERS]
        rows = [pn.Row(*inputs[i:i + 4], margin=0) for i in range(0, len(inputs), 4)]
        self.robot_box.objects = rows

    def _on_robot_preset(self, event: Any) -> None:
        if self._suspend:
            return
        self.state.robot_preset = event.new
        self._fill_robot_box()
        self._changed("robot")

    @staticmethod
    def _preset_options(kind: str) -> list[str]:
        return ["none", *S.CONTROLLER_PRESETS.get(kind, ())]

    def _on_type(self, event: Any) -> None:
        if self._suspend:
            return
        kind = self.w_type.value
        options = self._preset_options(kind)
        preset = self.w_preset.value if self.w_preset.value in options else "none"
        self._suspend += 1
        try:
            self.w_preset.options = options
            self.w_preset.value = preset
        finally:
            self._suspend -= 1
        self.state = self.state.with_controller(kind, None if preset == "none" else preset)
        self._fill_gains()
        self._changed("controllers[0]")

    def _fill_gains(self) -> None:
        """Gain rows, option and fuzzy widgets for the state's controller type."""
        kind = self.state.controller
        opts = S.controller_options(kind)
        c = "controllers[0]"
        rows = []
        for g in S.gain_names(kind):
            v = self.state.gains[g]
            path = f"{c}.{g}"
            rows.append(pn.pane.HTML(f"<b>{g}</b> {_GAIN_HELP.get(g, '')}", margin=(2, 5)))
            if S.is_vector_gain(v):
                col, _ = self._vector(g, path, lambda g=g: self.state.gains[g],
                                      lambda val, g=g: self.state.gains.__setitem__(g, val))
            else:
                col, _ = self._scalar(g, path, lambda g=g: self.state.gains[g],
                                      lambda val, g=g: self.state.gains.__setitem__(g, val))
            rows.append(col)
        self._suspend += 1
        try:
            self.gains_box.objects = rows
            for w, key in ((self.w_surface, "surface"), (self.w_shape, "shape"), (self.w_gravity, "gravity"),
                           (self.w_coriolis, "coriolis")):
                w.visible = key in opts
                if key in opts:
                    w.value = self.state.options[key]
            self.card_fuzzy.visible = kind == "FSMC"
            if kind == "FSMC":
                for key, inputs in self.fuzzy_inputs.items():
                    for j, w in enumerate(inputs):
                        w.value = float(self.state.fuzzy[key][j])
                self.w_defuzz.value = self.state.fuzzy["defuzzifier"]
        finally:
            self._suspend -= 1

    def _set_auto_clamp(self, value: bool) -> None:
        self.state.fuzzy_auto_clamp = bool(value)
        self._sync_clamp_widgets()

    def _sync_clamp_widgets(self) -> None:
        for key in ("K1", "K2"):
            for w in self.fuzzy_inputs.get(key, ()):
                w.disabled = self.state.fuzzy_auto_clamp

    def _set_reference(self, value: str) -> None:
        self.state.reference = value
        self.circle_box.visible = value == "cartesian-circle"

    def _set_center(self, i: int, value: Any) -> None:
        center = list(self.state.circle["center"])
        center[i] = value
        self._set_circle("center", tuple(center))

    def _set_circle(self, key: str, value: Any) -> None:
        self.state.circle = {**self.state.circle, key: value}

    def _set_tau(self, values: tuple | None = None) -> None:
        if values is not None:
            self._tau = values
        self.state.tau_max = tuple(self._tau) if self.w_saturate.value else (math.inf,) * 4

    # ================================================================== outputs
    def _make_outputs(self) -> None:
        # Fixed sizes: a pane whose size may change makes the browser lay out the whole page again.
        self.spinner = pn.pane.HTML(_BUSY, width=120, height=26, margin=(8, 5))
        self.status = pn.pane.HTML(self._status_html("starting: preparing the first run"), margin=(8, 5),
                                   width=560, height=26)
        self.badge = pn.pane.HTML("", margin=(4, 5), width=320, height=100)
        self.sentence = pn.pane.HTML("", margin=(0, 5), width=960, height=68)
        self.metrics = pn.pane.HTML("", margin=(0, 5), width=620, height=_METRICS_HEIGHT[False])
        self.global_error = _ErrorLine("")
        self.w_pin = _widget(pn.widgets.Button, "pin this run", button_type="primary", width=120,
                             css_classes=["w-pin"])
        self.w_unpin = _widget(pn.widgets.Button, "unpin", width=80, css_classes=["w-unpin"], disabled=True)
        self.w_pin.on_click(lambda _e: self._pin())
        self.w_unpin.on_click(lambda _e: self._unpin())
        self.w_toml = _widget(pn.widgets.FileDownload, "config (TOML)", callback=self._toml_bytes, filename=S.SOURCE,
                              button_type="success", width=150, css_classes=["w-download-toml"])
        self.w_npz = _widget(pn.widgets.FileDownload, "result (npz)", callback=self._npz_bytes,
                             filename="scara-app.npz", button_type="success", width=150,
                             css_classes=["w-download-npz"])
        self.w_player = _widget(pn.widgets.Player, "time", start=0, end=1, value=0, interval=60, loop_policy="loop",
                                width=380, show_loop_controls=False, css_classes=["w-player"])
        self.w_player.param.watch(self._on_frame, "value")
        self.frame_label = pn.pane.HTML("t = 0 s", margin=(5, 5))

    @staticmethod
    def _status_html(text: str, run: int = 0, state: str = "busy") -> str:
        return (f'<span class="scara-status" data-run="{run}" data-state="{state}">{html.escape(text)}</span>')

    def _make_plots(self) -> None:
        self.sources: dict[tuple[str, str, int], ColumnDataSource] = {}
        self.figures: dict[tuple[str, int], Any] = {}
        # A fixed, shared time axis: a shared data range would re-render every plot per changed source.
        self.x_range = x_range = Range1d(0.0, self.state.t_final)
        grid = []
        for sig, label in SIGNALS:
            row = []
            for j, jn in enumerate(JOINT_NAMES):
                kw: dict[str, Any] = {"y_axis_type": "log"} if sig == "e" else {}
                f = figure(width=240, height=160, x_range=x_range, tools="pan,wheel_zoom,box_zoom,reset,save",
                           toolbar_location=None, title=f"{label} {jn} [{_units(sig, j)}]", name=f"fig-{sig}-{jn}",
                           **kw)
                f.title.text_font_size = "11px"
                f.xaxis.axis_label = "t [s]" if sig == "k" else None
                f.min_border_left = 45
                for which, color, width, dash in (("pin", _PIN_COLOR, 1.2, "dashed"),
                                                  ("cur", _COLORS[j], 1.3, "solid")):
                    name = f"src-pin-{sig}-{jn}" if which == "pin" else f"src-{sig}-{jn}"
                    src = ColumnDataSource({"t": np.zeros(0), "y": np.zeros(0)}, name=name)
                    f.line("t", "y", source=src, color=color, line_width=width, line_dash=dash)
                    self.sources[(which, sig, j)] = src
                self.figures[(sig, j)] = f
                row.append(pn.pane.Bokeh(f, margin=0))
            grid.append(pn.Row(*row, margin=0))
        self.signal_grid = pn.Column(*grid, margin=0)

        # arm: top (x-y) and side (r-z) views
        self.arm_src = {k: ColumnDataSource({"x": np.zeros(0), "y": np.zeros(0)}, name=f"arm-{k}")
                        for k in ("top", "side", "top_path", "side_path", "top_ref", "side_ref", "top_pin",
                                  "side_pin", "top_tool", "side_tool")}
        top = figure(width=330, height=330, match_aspect=True, title="top view (x-y)", toolbar_location=None,
                     name="arm-top-figure", x_range=Range1d(-1.0, 1.0), y_range=Range1d(-1.0, 1.0))
        side = figure(width=420, height=330, title="side view (r-z; z = -d3)", toolbar_location=None,
                      name="arm-side-figure", x_range=Range1d(-0.1, 1.0), y_range=Range1d(-0.5, 0.1))
        self.arm_figs = (top, side)
        self.annulus = ColumnDataSource({"x": [0.0], "y": [0.0], "inner": [0.1], "outer": [0.9]})
        top.annulus("x", "y", inner_radius="inner", outer_radius="outer", source=self.annulus, fill_color="#eeeeee",
                    line_color="#bbbbbb")
        for fig, view in ((top, "top"), (side, "side")):
            fig.xaxis.axis_label = "x [m]" if view == "top" else "r [m]"
            fig.yaxis.axis_label = "y [m]" if view == "top" else "z [m]"
            fig.line("x", "y", source=self.arm_src[f"{view}_ref"], color="black", line_dash="dashed",
                     legend_label="reference")
            fig.line("x", "y", source=self.arm_src[f"{view}_pin"], color=_PIN_COLOR, line_dash="dotted",
                     legend_label="pinned tool path")
            fig.line("x", "y", source=self.arm_src[f"{view}_path"], color="#d62728", legend_label="tool path")
            fig.line("x", "y", source=self.arm_src[view], color="#1f77b4", line_width=6, line_cap="round")
            fig.scatter("x", "y", source=self.arm_src[view], size=7, color="#222222")
            fig.scatter("x", "y", source=self.arm_src[f"{view}_tool"], size=9, color="#ff9900", line_color="black")
            fig.legend.label_text_font_size = "9px"
            fig.legend.location = "bottom_left" if view == "top" else "bottom_right"
            fig.legend.background_fill_alpha = 0.6
        side.line([0, 0], [-0.5, 0.1], color="#555555", line_width=8)

        # fuzzy membership functions and k_fuz(|s|)
        self.mf_src = [ColumnDataSource({"x": np.zeros(0), "y": np.zeros(0)}, name=f"mf-{lab}") for lab in LABELS]
        self.kf_src = [ColumnDataSource({"x": np.zeros(0), "y": np.zeros(0)}, name=f"kfuz-{jn}") for jn in JOINT_NAMES]
        mf = figure(width=370, height=210, title="input sets of |s| (joint q1)", toolbar_location=None,
                    name="mf-figure")
        for lab, src, color in zip(LABELS, self.mf_src, _MF_COLORS, strict=True):
            mf.line("x", "y", source=src, color=color, line_width=2, legend_label=lab)
        mf.legend.label_text_font_size = "9px"
        mf.legend.orientation = "horizontal"
        mf.xaxis.axis_label = "|s| [rad/s]"
        kf = figure(width=370, height=210, title="k_fuz(|s|) = clamp(N k_f, K1, K2)", toolbar_location=None,
                    name="kfuz-figure", x_axis_type="log")
        for jn, src, color in zip(JOINT_NAMES, self.kf_src, _COLORS, strict=True):
            kf.line("x", "y", source=src, color=color, line_width=2, legend_label=jn)
        kf.legend.label_text_font_size = "9px"
        kf.xaxis.axis_label = "|s| [rad/s, m/s for d3]"
        kf.yaxis.axis_label = "1/s"
        self.mf_fig, self.kf_fig = mf, kf
        self.w_mf_joint = _widget(pn.widgets.Select, "membership functions of joint", options=list(JOINT_NAMES),
                                  value="q1", width=150)
        self.w_mf_joint.param.watch(lambda _e: self._draw_mf(self._scheduler), "value")
        self._scheduler = None

    def _make_layout(self) -> Any:
        header = pn.Row(
            pn.pane.HTML("<h2 style='margin:4px 0'>scara app</h2>", margin=(0, 10)), self.spinner, self.status,
            margin=0)
        sidebar = pn.Column(
            self.card_robot, self.card_controller, self.card_fuzzy, self.card_model, self.card_scenario,
            self.card_perturbations, width=395, height=1330, scroll=True, margin=(0, 5))
        actions = pn.Column(pn.Row(self.w_pin, self.w_unpin, margin=0), pn.Row(self.w_toml, self.w_npz, margin=0),
                            margin=0)
        arm = pn.Column(pn.Row(pn.pane.Bokeh(self.arm_figs[0], margin=0), pn.pane.Bokeh(self.arm_figs[1], margin=0),
                               margin=0), pn.Row(self.w_player, self.frame_label, margin=0), margin=0)
        main = pn.Column(
            self.global_error.pane, self.sentence, pn.Row(self.metrics, pn.Column(self.badge, actions, margin=0),
                                                          margin=0),
            self.signal_grid, arm, margin=0)
        return pn.Column(header, pn.Row(sidebar, main, margin=0), margin=5)

    # ================================================================== the worker's side
    def _ui(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` where it may change the page: the session's event loop (server), or here."""
        doc = self.doc
        if doc is not None and doc.session_context is not None:
            doc.add_next_tick_callback(fn)
        else:
            fn()

    def _started(self, _job: tuple[int, S.AppState]) -> None:
        self._ui(self._refresh_busy)

    def _compute(self, job: tuple[int, S.AppState]) -> dict[str, Any]:
        """On the worker thread: build, simulate, measure, and prepare what the plots show."""
        def built(exp: Experiment) -> None:
            sched = getattr(exp.controllers[0], "scheduler", None)
            if sched is not None and sched != self._scheduler:  # redraw only a changed schedule
                self._ui(lambda: self._draw_mf(sched))

        run = simulate_state(job[1], on_built=built)
        return {"run": run, "series": _series(run), "frames": _frames(run)}

    def _finished(self, job: tuple[int, S.AppState], value: dict[str, Any] | None,
                  error: BaseException | None) -> None:
        number = job[0]
        if error is None:
            self._ui(lambda: self._apply(value, number))
        elif isinstance(error, ConfigError):
            self._ui(lambda: self._show_error(str(error), number))
        else:
            traceback.print_exception(error, file=sys.stderr)
            self._ui(lambda: self._show_error(f"internal error: {type(error).__name__}: {error}", number,
                                              config=False))

    # ================================================================== on the event loop
    def _refresh_busy(self) -> None:
        text = _BUSY if self._shown < self._submitted else _IDLE
        if self.spinner.object != text:
            self.spinner.object = text

    def _show_error(self, message: str, number: int, *, config: bool = True) -> None:
        """Show the CLI's line beside the widgets its key path names (else the last changed ones);
        the plots keep the last good run."""
        if number < self._shown:  # an older job's message, arrived late
            return
        line = f"scara: error: {message}"
        for e in self._errors.values():
            e.clear()
        target = self._error_target(_key_path(message) if config else None)
        if target is not None:
            target.show(line)
        self.global_error.show(line)
        self._shown = max(self._shown, number)
        self._refresh_busy()
        good = f"the plots show the last good run (#{self.runs})" if self.runs else "no run yet"
        self.status.object = self._status_html(f"error: not simulated; {good}", self.runs, "error")

    def _error_target(self, path: str | None) -> _ErrorLine | None:
        if path is not None:
            best = None
            for p in self._errors:
                if p and (path == p or path.startswith(p + ".") or path.startswith(p + "[")):
                    if best is None or len(p) > len(best):
                        best = p
            if best is not None:
                return self._errors[best]
        return self._errors.get(self._last_group) if self._last_group else None

    def _apply(self, value: dict[str, Any], number: int) -> None:
        if number < self._shown:  # an older job's result, arrived late
            return
        run: AppRun = value["run"]
        self.current = run
        self.runs += 1
        for e in self._errors.values():
            e.clear()
        self.global_error.clear()
        for (sig, j), (t, y) in value["series"].items():
            self.sources[("cur", sig, j)].data = {"t": t, "y": y}
        for (sig, j), f in self.figures.items():
            if sig in ("s", "k") and not value["series"][(sig, j)][0].size:
                title = f"{dict(SIGNALS)[sig]} {JOINT_NAMES[j]}: no sliding variable ({run.controller.name})"
            else:
                title = f"{dict(SIGNALS)[sig]} {JOINT_NAMES[j]} [{_units(sig, j)}]"
            if f.title.text != title:
                f.title.text = title
        t_end = float(run.result.t[-1]) if len(run.result) else run.experiment.t_final
        if (self.x_range.start, self.x_range.end) != (0.0, t_end):
            self.x_range.start, self.x_range.end = 0.0, t_end
        self._frames = value["frames"]
        self._set_arm_scene(run)
        n = len(self._frames["t"])
        self._suspend += 1
        try:
            self.w_player.end = max(n - 1, 1)
            self.w_player.value = min(self.w_player.value, n - 1)
        finally:
            self._suspend -= 1
        self._on_frame(None)
        self._render_metrics()
        self.badge.object = (f'<span class="badge badge-{run.badge.level}" data-level="{run.badge.level}" '
                             f'title="{html.escape(run.badge.rule)}">{html.escape(run.badge.text)}</span>'
                             f'<div style="font-size:10px;max-width:420px">{html.escape(run.badge.rule)}</div>')
        self._apply_sentence()
        self._shown = max(self._shown, number)
        self._refresh_busy()
        status = "ok" if run.result.ok else "diverged"
        self.status.object = self._status_html(
            f"run #{self.runs}: {run.controller.name}, {len(run.result)} samples, simulated and measured in "
            f"{run.wall_time_s * 1e3:.0f} ms" + ("" if run.result.ok else " - DIVERGED"), self.runs, status)

    def _render_metrics(self) -> None:
        runs = [("this run", "current", self.current)]
        if self.pinned is not None:
            runs.append(("pinned", "pinned", self.pinned))
        head = "".join(f"<th>{jn}</th>" for jn in JOINT_NAMES)
        rows = []
        for key, label in SHOWN_METRICS:
            for _name, cls, run in runs:
                if run is None or run.metrics is None:
                    continue
                cells = []
                for j, (v, unit) in enumerate(next(r for r in metric_rows(run.metrics) if r[0] == key)[2]):
                    cells.append(f'<td data-key="{key}" data-joint="{JOINT_NAMES[j]}" data-run="{cls}" '
                                 f'data-value="{v!r}">{_fmt(v)} {html.escape(unit)}</td>')
                rows.append(f'<tr class="{cls}"><td class="label">{html.escape(label)}'
                            f'{" (pinned)" if cls == "pinned" else ""}</td>{"".join(cells)}</tr>')
        self.metrics.object = (f'<table class="scara-metrics" data-runs="{self.runs}"><tr><th class="label">metric'
                               f'</th>{head}</tr>{"".join(rows)}</table>')

    # ------------------------------------------------------------------ the arm
    def _set_arm_scene(self, run: AppRun) -> None:
        robot = run.experiment.robot
        reach = robot.a1 + robot.a2
        top, side = self.arm_figs
        lim = 1.12 * reach
        top.x_range.start, top.x_range.end, top.y_range.start, top.y_range.end = -lim, lim, -lim, lim
        self.annulus.data = {"x": [0.0], "y": [0.0], "inner": [abs(robot.a1 - robot.a2)], "outer": [reach]}
        fr = self._frames
        zmin = float(np.nanmin(np.concatenate([fr["z"], fr["ref_z"], [-float(robot.q_max[2])]])))
        side.x_range.start, side.x_range.end = -0.12 * reach, 1.1 * reach
        side.y_range.start, side.y_range.end = zmin - 0.05, 0.1
        self.arm_src["top_ref"].data = {"x": fr["ref_x"], "y": fr["ref_y"]}
        self.arm_src["side_ref"].data = {"x": fr["ref_r"], "y": fr["ref_z"]}
        pin = self._pin_frames
        self.arm_src["top_pin"].data = {"x": pin.get("x", np.zeros(0)), "y": pin.get("y", np.zeros(0))}
        self.arm_src["side_pin"].data = {"x": pin.get("r", np.zeros(0)), "y": pin.get("z", np.zeros(0))}

    def _on_frame(self, _event: Any) -> None:
        fr = self._frames
        if not fr:
            return
        i = int(min(max(self.w_player.value, 0), len(fr["t"]) - 1))
        ex, ey, x, y, z, r = (float(fr[k][i]) for k in ("ex", "ey", "x", "y", "z", "r"))
        self.arm_src["top"].data = {"x": [0.0, ex, x], "y": [0.0, ey, y]}
        self.arm_src["top_tool"].data = {"x": [x], "y": [y]}
        self.arm_src["side"].data = {"x": [0.0, r, r], "y": [0.0, 0.0, z]}
        self.arm_src["side_tool"].data = {"x": [r], "y": [z]}
        self.arm_src["top_path"].data = {"x": fr["x"][: i + 1], "y": fr["y"][: i + 1]}
        self.arm_src["side_path"].data = {"x": fr["r"][: i + 1], "y": fr["z"][: i + 1]}
        self.frame_label.object = f'<span class="scara-frame" data-frame="{i}">t = {fr["t"][i]:.3f} s</span>'

    # ------------------------------------------------------------------ fuzzy plot
    def _draw_mf(self, scheduler: Any) -> None:
        self._scheduler = scheduler
        if scheduler is None:
            return
        j = JOINT_NAMES.index(self.w_mf_joint.value)
        s_max = float(scheduler.centers[j, -1])
        x = np.linspace(0.0, 1.3 * s_max, 300)
        mu = scheduler.memberships(j, x)
        for lab, src in enumerate(self.mf_src):
            src.data = {"x": x, "y": mu[:, lab]}
        self.mf_fig.title.text = f"input sets of |s| (joint {JOINT_NAMES[j]})"
        self.mf_fig.xaxis.axis_label = f"|s| [{JOINT_UNITS[j]}/s]"
        xs = np.logspace(-4, np.log10(1.5 * float(scheduler.centers[:, -1].max())), 300)
        k = scheduler.gain(np.repeat(xs[:, None], 4, axis=1))
        for jj, src in enumerate(self.kf_src):
            src.data = {"x": xs, "y": k[:, jj]}

    # ------------------------------------------------------------------ pin and downloads
    def _pin(self) -> None:
        if self.current is None:
            return
        self.pinned = self.current
        for (which, sig, j), src in self.sources.items():
            if which == "cur":
                self.sources[("pin", sig, j)].data = dict(src.data)
        self._pin_frames = dict(self._frames)
        self.w_unpin.disabled = False
        self.metrics.height = _METRICS_HEIGHT[True]  # one layout change per pin, none per run
        self._set_arm_scene(self.current)
        self._render_metrics()
        self._apply_sentence()

    def _unpin(self) -> None:
        self.pinned = None
        self._pin_frames = {}
        for (which, _sig, _j), src in self.sources.items():
            if which == "pin":
                src.data = {"t": np.zeros(0), "y": np.zeros(0)}
        self.w_unpin.disabled = True
        self.metrics.height = _METRICS_HEIGHT[False]
        if self.current is not None:
            self._set_arm_scene(self.current)
        self._render_metrics()
        self._apply_sentence()

    def _apply_sentence(self) -> None:
        if self.current is None:
            return
        pinned = (f'<div class="scara-pinned-sentence" style="font-size:12px;color:#b35900"><b>pinned (dashed):</b> '
                  f'{html.escape(self.pinned.sentence)}</div>' if self.pinned is not None else "")
        self.sentence.object = (f'<div class="scara-sentence" style="font-size:12px"><b>this run:</b> '
                                f'{html.escape(self.current.sentence)}</div>{pinned}')

    def _toml_bytes(self) -> io.BytesIO:
        """The config the page simulated last, as TOML (runnable by ``scara simulate``)."""
        raw = self.current.raw if self.current is not None else self.state.to_raw()
        head = (f"# Written by 'scara app': the config of the run shown on the page.\n"
                f"# Run it with: scara simulate {S.SOURCE}\n\n")
        return io.BytesIO((head + tomli_w.dumps(raw)).encode("utf-8"))

    def _npz_bytes(self) -> io.BytesIO:
        """The last run's :class:`Result`, written by :meth:`Result.save`."""
        if self.current is None:
            return io.BytesIO(b"")
        with tempfile.TemporaryDirectory() as tmp:
            path = self.current.result.save(Path(tmp) / "scara-app.npz")
            return io.BytesIO(path.read_bytes())


# ---------------------------------------------------------------------------------------- worker helpers
def _series(run: AppRun) -> dict[tuple[str, int], tuple[np.ndarray, np.ndarray]]:
    r = run.result
    out = {}
    for sig, _ in SIGNALS:
        arr = np.abs(r.e) if sig == "e" else getattr(r, sig)
        for j in range(4):
            y = arr[:, j]
            if np.all(np.isnan(y)):
                out[(sig, j)] = (np.zeros(0), np.zeros(0))
                continue
            t, yy = minmax_decimate(r.t, y, N_DISPLAY)
            if sig == "e":
                yy = np.where(yy > 0, yy, np.nan)  # a log axis cannot show 0
            out[(sig, j)] = (t.astype(np.float32), yy.astype(np.float32))
    return out


def _frames(run: AppRun) -> dict[str, np.ndarray]:
    r = run.result
    idx = animation_indices(r)
    fr = arm_frames(run.experiment.robot, r.q[idx], r.q_ref[idx])
    fr["t"] = r.t[idx]
    return fr


def _css_name(path: str) -> str:
    return "w-" + re.sub(r"[^A-Za-z0-9]+", "-", path).strip("-")


_GAIN_HELP = {
    "lam": "surface slope λ [1/s]", "Q": "switching gain [rad/s², m/s² for d3]", "K": "proportional rate [1/s]",
    "alpha": "exponential smoothing exp(-α/|s|) [rad/s]", "phi": "boundary layer φ [rad/s]",
    "k1": "super-twisting k1 [√(rad/s)/s]", "k2": "super-twisting k2 [rad/s³]", "Kp": "proportional gain",
    "Ki": "integral gain", "Kd": "derivative gain",
}
_FUZZY_HELP = {"N": "k_fuz = N k_f [1/s]", "s_max": "where the VL set peaks [rad/s, m/s for d3]",
               "K1": "lower clamp of k_fuz [1/s]", "K2": "upper clamp of k_fuz [1/s]"}


def build(state: S.AppState | None = None, *, delay: float = DEBOUNCE_S) -> Any:
    """The page as a Panel object: ``pn.serve(build)`` serves it, a notebook displays it."""
    return AppView(state, delay=delay).layout
