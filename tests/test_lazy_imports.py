"""Start-up cost: what each entry point imports, checked in a fresh interpreter (``sys.modules``).

The CLI parses arguments and answers ``--help``/``--version`` without numba, matplotlib, scipy,
dask or pandas; ``import scara_control`` loads no compiled kernels and no plotting; the simulator
and a ``scara simulate`` without figures load no matplotlib. (Timings are measured in
benchmarks/bench_latency.py, not asserted here.)"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

HEAVY = ("numba", "matplotlib", "scipy", "dask", "distributed", "pandas", "pyarrow", "rich")


def loaded_after(code: str, cwd=None) -> set[str]:
    """The top-level packages of ``HEAVY`` in ``sys.modules`` after running ``code`` in a fresh process."""
    script = textwrap.dedent(code) + textwrap.dedent(f"""
        import json, sys
        print("\\n" + json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}))))
        """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


CLI = """
from scara_control.cli import main
try:
    main({argv!r})
except SystemExit as exc:
    assert exc.code == 0, exc.code
"""


def test_version_and_help_import_nothing_heavy():
    assert loaded_after(CLI.format(argv=["--version"])) == set()
    assert loaded_after(CLI.format(argv=["--help"])) == set()


@pytest.mark.parametrize("command", ["simulate", "sweep", "reproduce", "plot", "compare", "presets", "export",
                                     "animate", "init", "demo"])
def test_subcommand_help_imports_nothing_heavy(command):
    assert loaded_after(CLI.format(argv=[command, "--help"])) == set()


def test_import_scara_control_loads_no_kernels_and_no_plotting():
    assert loaded_after("import scara_control") == set()
    assert loaded_after("from scara_control import Robot, SimOptions, thesis_reference") == set()


def test_the_simulator_loads_no_plotting_library():
    loaded = loaded_after("""
        from scara_control import FuzzySMC, RigidBodyDynamics, Robot, simulate, thesis_reference
        plant = RigidBodyDynamics(Robot.thesis())
        r = simulate(plant, FuzzySMC.thesis(plant), thesis_reference(), 0.01)
        assert r.ok
        """)
    assert "numba" in loaded  # the kernels, loaded when first used
    assert not loaded & {"matplotlib", "pandas", "dask", "distributed", "rich"}


def test_simulate_without_plots_loads_no_plotting_library(tmp_path):
    cfg = tmp_path / "e.toml"
    cfg.write_text('[[controllers]]\ntype = "SMC"\npreset = "thesis"\n[simulation]\nt_final = 0.02\n')
    loaded = loaded_after(CLI.format(argv=["simulate", str(cfg), "--out", str(tmp_path / "out"), "--quiet",
                                           "--no-plots"]))
    assert not loaded & {"matplotlib", "pandas", "dask", "distributed", "rich"}
    assert (tmp_path / "out" / "SMC.npz").is_file()


def test_plotting_a_saved_run_loads_no_compiled_kernels(tmp_path):
    """``scara plot`` draws what a result file holds: no simulator, no numba (0.3 s of start-up)."""
    cfg = tmp_path / "e.toml"
    cfg.write_text('[[controllers]]\ntype = "SMC"\npreset = "thesis"\n[simulation]\nt_final = 0.02\n')
    assert loaded_after(CLI.format(argv=["simulate", str(cfg), "--out", str(tmp_path / "out"), "--quiet",
                                         "--no-plots"]))
    loaded = loaded_after(CLI.format(argv=["plot", str(tmp_path / "out" / "SMC.npz"), "--out",
                                           str(tmp_path / "fig.png")]))
    assert "matplotlib" in loaded and not loaded & {"numba", "scipy", "pandas", "dask"}
    assert (tmp_path / "fig.png").stat().st_size > 0
