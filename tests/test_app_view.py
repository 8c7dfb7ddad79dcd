"""The Panel page without a browser: an :class:`AppView` outside a server (its worker's results are
applied on the worker thread), driven by setting widget values as the browser would."""

from __future__ import annotations

import html
import re
import tomllib

import numpy as np
import pytest

pytest.importorskip("panel")

from scara_control.app import state as S  # noqa: E402
from scara_control.app.run import SHOWN_METRICS  # noqa: E402
from scara_control.app.view import AppView  # noqa: E402
from scara_control.control.controllers import SuperTwistingSMC  # noqa: E402
from scara_control.experiments.config import ConfigError  # noqa: E402
from scara_control.model.params import JOINT_NAMES  # noqa: E402


@pytest.fixture
def view():
    v = AppView(S.AppState(t_final=1.0), delay=0.0)
    assert v.worker.wait_idle(120.0)
    yield v
    v.worker.close()


def _settle(v: AppView) -> None:
    assert v.worker.wait_idle(60.0)


def _cells(v: AppView) -> dict[tuple[str, str, str], float]:
    return {(k, j, r): float(x) for k, j, r, x in
            re.findall(r'data-key="(\w+)" data-joint="(\w+)" data-run="(\w+)" data-value="([^"]+)"', v.metrics.object)}


def test_the_page_shows_the_runs_metrics_and_series(view):
    run = view.current
    assert run is not None and view.runs == 1
    cells = _cells(view)
    for key, _ in SHOWN_METRICS:
        for j, jn in enumerate(JOINT_NAMES):
            assert cells[(key, jn, "current")] == float(run.metrics[key][j])  # full precision, no rounding
    t = view.sources[("cur", "u", 0)].data["t"]
    assert 100 < t.size <= 1002 and t[-1] == pytest.approx(run.result.t[-1], rel=1e-7)  # float32 for display
    assert 'data-busy="0"' in view.spinner.object and 'data-state="ok"' in view.status.object
    assert tomllib.loads(view._toml_bytes().getvalue().decode()) == run.raw  # the download is what ran


def test_switching_the_controller_type_rebuilds_its_widgets(view):
    view.w_type.value = "STA-SMC"
    _settle(view)
    assert isinstance(view.current.controller, SuperTwistingSMC)
    labels = [o.object for o in view.gains_box.objects if hasattr(o, "object") and isinstance(o.object, str)]
    shown = [re.match(r"<b>(\w+)</b>", x).group(1) for x in labels if x.startswith("<b>")]
    assert shown == list(S.gain_names("STA-SMC"))
    assert view.w_preset.options == ["none"] and view.w_preset.value == "none"
    assert not view.card_fuzzy.visible and not view.w_shape.visible and view.w_surface.visible
    assert view.w_gravity.value is True  # no preset: the class default


@pytest.mark.parametrize(("change", "path"), [
    (lambda v: setattr(v.fuzzy_inputs["N"][3], "value", -4.0), "controllers[0].fuzzy.N"),
    (lambda v: setattr(v.w_t_final, "value", 9.0), "reference"),  # d3 = 0.05 + 0.05 t leaves [0, 0.4] m
    (lambda v: setattr(v.w_reference, "value", "cartesian-circle") or setattr(
        v.circle_box.objects[2], "value", 0.6), "reference"),
])
def test_a_bad_value_shows_the_clis_line_at_its_widgets_and_keeps_the_run(view, change, path):
    good = view.current
    change(view)
    _settle(view)
    with pytest.raises(ConfigError) as info:
        S.build(view.state)
    line = f"scara: error: {info.value}"
    shown = [p for p, e in view._errors.items() if e.pane.visible]
    assert shown == [path]
    assert html.escape(line) in view._errors[path].pane.object
    assert view.current is good and 'data-state="error"' in view.status.object


def test_pin_and_unpin(view):
    cur = view.sources[("cur", "e", 1)].data["y"]
    view._pin()
    np.testing.assert_array_equal(view.sources[("pin", "e", 1)].data["y"], cur)
    view.gains_box.objects[1].objects[0].objects[0].value = 20.0  # lam q1: 30 -> 20
    _settle(view)
    assert view.current.controller.lam[0] == 20.0
    assert not np.array_equal(view.sources[("cur", "e", 1)].data["y"], cur)
    assert 'data-run="pinned"' in view.metrics.object and view.pinned.controller.lam[0] == 30.0
    view._unpin()
    assert view.sources[("pin", "e", 1)].data["y"].size == 0 and 'data-run="pinned"' not in view.metrics.object


def test_build_returns_the_page_for_a_notebook():
    import panel as pn

    from scara_control.app import build

    page = build(S.AppState(t_final=0.5))
    assert isinstance(page, pn.viewable.Viewable)
    html_text = pn.panel(page).objects[0].objects[0].object  # the header's title
    assert "scara app" in html_text
