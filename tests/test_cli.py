"""The simpilco command line: tables, simulate, generated learner flags, error reporting."""

import argparse
import json
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from simpilco import __version__, cli
from simpilco.cli import options
from simpilco.systems import get_system, system_names


def test_systems_lists_every_named_system_with_its_parameters(capsys):
    assert cli.main(["systems"]) == 0
    out = capsys.readouterr().out
    for name in system_names():
        s = get_system(name)
        line = next(ln for ln in out.splitlines() if ln.split()[:1] == [name])
        for value in (s.config.k, s.u_max, s.dt, s.config.duration):
            assert f"{value:g}" in line.split(), (name, line)
    for shared in ("delta=0.3", "m_cart=0.5", "noise_std=0.01", "substeps="):
        assert shared in out
    for name in ("cartpole-rig", "mountain-car"):
        assert any(ln.split()[:1] == [name + ":"] for ln in out.splitlines()), name


def test_simulate_writes_plot_and_data(tmp_path, capsys):
    out = tmp_path / "sim"
    rc = cli.main(
        ["simulate", "--system", "pendulum-spring/k100", "--policy", "random", "--out", str(out)]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert str(out / "simulate.png") in printed and str(out / "simulate.npz") in printed
    assert (out / "simulate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "simulate.npz") as d:
        s = get_system("pendulum-spring/k100")
        assert d["real_states"].shape == d["simplified_states"].shape == (s.horizon + 1, 2)
        assert d["controls"].shape == (s.horizon, 1)
        assert np.all(np.abs(d["controls"]) <= s.u_max)
        np.testing.assert_array_equal(d["simplified_states"][0], d["x0"])


def _simulate(tmp_path, *args):
    out = tmp_path / "-".join(a.replace("/", "_") for a in args)
    assert cli.main(["simulate", *args, "--out", str(out)]) == 0
    return dict(np.load(out / "simulate.npz"))


def test_simulate_is_reproducible_and_shows_the_model_gap(tmp_path):
    a = _simulate(tmp_path, "--system", "cartpole-band/k50", "--seed", "3")
    b = _simulate(tmp_path, "--system", "cartpole-band/k50", "--seed", "3", "--set", "k=50")
    np.testing.assert_array_equal(a["real_states"], b["real_states"])
    c = _simulate(tmp_path, "--system", "cartpole-band/k50", "--seed", "4")
    assert not np.allclose(a["real_states"], c["real_states"])
    # The band makes the real cart differ from the simplified one by far more than noise.
    assert np.max(np.abs(a["real_states"][:, 0] - a["simplified_states"][:, 0])) > 0.1


def test_simulate_without_noise_and_stiffness_reproduces_the_model(tmp_path):
    d = _simulate(
        tmp_path,
        "--system",
        "pendulum",
        "--policy",
        "swing",
        "--set",
        "noise_std=0",
        "--set",
        "k=0",
    )
    np.testing.assert_allclose(d["real_states"], d["simplified_states"], atol=1e-12)
    zero = _simulate(tmp_path, "--system", "cartpole", "--policy", "zero")
    np.testing.assert_array_equal(zero["controls"], 0.0)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--system", "pendulum-spring/k7"], ["unknown system", *system_names()]),
        (["--set", "k=-1"], ["stiffness k must be >= 0", "-1"]),
        (["--set", "dt=0"], ["control period dt must be > 0"]),
        (["--set", "duration=0.05"], ["duration must be >= dt", "one control step"]),
        (["--set", "substeps=0"], ["substeps", "integer >= 1"]),
        (["--set", "spring=3"], ["unknown parameter", "spring"]),
        (["--set", "k"], ["--set expects FIELD=VALUE"]),
    ],
)
def test_bad_input_exits_2_with_the_message_and_no_traceback(tmp_path, capsys, args, words):
    rc = cli.main(["simulate", *args, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ")
    for word in words:
        assert word in err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_usage_errors_and_help_return_codes(capsys):
    assert cli.main(["no-such-command"]) == 2
    assert cli.main(["simulate", "--policy", "clever"]) == 2
    assert cli.main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out


def test_version_prints_the_package_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out == f"simpilco {__version__}\n"


def test_console_entry_exits_2_without_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "simpilco.cli", "simulate", "--set", "k=-1", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "error: stiffness k must be >= 0, got -1.0" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_override_values_are_parsed():
    assert cli.parse_overrides(["k=150", "dt=0.05", "init_mean=0,0.5", "b= 0"]) == {
        "k": 150,
        "dt": 0.05,
        "init_mean": (0, 0.5),
        "b": 0,
    }


def test_commands_live_in_one_table():
    assert {"systems", "simulate"} <= set(cli.COMMANDS)
    for command in cli.COMMANDS.values():
        assert callable(command.configure) and callable(command.run) and command.help


def test_heavy_modules_load_lazily():
    code = (
        "import sys, simpilco.cli, simpilco.systems; "
        "print(sorted(m for m in ('matplotlib', 'rich') if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_ci_runs_exactly_the_readmes_test_command():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    blocks = [b.split("```", 1)[0].strip() for b in readme.split("```bash\n")[1:]]
    install_and_run, test = blocks[0], blocks[1]
    assert install_and_run.endswith("simpilco learn")  # the main job on its defaults
    ci_lines = (root / ".ci" / "run").read_text().strip().splitlines()
    assert ci_lines[-1] == test
    assert "set -euo pipefail" in ci_lines and "rm -rf .venv" in ci_lines


# ---- what --help loads -----------------------------------------------------------

_LOADED = """
import contextlib, io, json, sys
import simpilco
at_import = [m for m in ("jax", "matplotlib", "rich") if m in sys.modules]
from simpilco.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(sys.argv[1:])
after = [m for m in ("jax", "matplotlib", "rich") if m in sys.modules]
print(json.dumps({"code": code, "at_import": at_import, "after": after}))
"""


def _loaded_by(argv):
    proc = subprocess.run(
        [sys.executable, "-c", _LOADED, *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["code"] == 0
    return set(result["at_import"]), set(result["after"])


_LIGHT = (
    [["--help"], ["--version"]]
    + [[name, "--help"] for name in ("systems", "resume", "plot", "export", "benchmark-report")]
    + [["simulate", "--help"], ["benchmark", "--help"]]
)


@pytest.mark.parametrize("argv", _LIGHT, ids=" ".join)
def test_help_loads_nothing_heavy_beyond_the_package_root(argv):
    at_import, after = _loaded_by(argv)
    assert after == at_import


@pytest.mark.parametrize(
    "argv",
    [*_LIGHT, ["learn", "--help"]],
    ids=" ".join,
)
def test_help_does_not_import_jax(argv):
    _, after = _loaded_by(argv)
    assert after == set()


def test_the_systems_table_loads_no_jax():
    """``simpilco systems`` reads the configurations alone; only its table needs rich."""
    _, after = _loaded_by(["systems"])
    assert after == {"rich"}


# ---- learner flags generated from option specifications ----------------------------


@dataclass(frozen=True)
class _Spec:
    name: str
    type: type
    default: Any
    help: str
    learners: tuple[str, ...]
    choices: tuple[str, ...] | None = None


_ALL = ("pilco", "difference", "residual")
_STAND_IN = (
    _Spec("max_rollouts", int, 15, "budget of real rollouts", _ALL),
    _Spec("confirm_rollouts", int, 1, "iterations after the first success", _ALL),
    _Spec("n_centres", int, 0, "RBF centres of the policy; 0 = automatic", _ALL),
    _Spec("cma_sigma", float, 1.0, "initial CMA-ES step size", ("difference", "residual")),
    _Spec("cma_anchor", bool, True, "anchor half the centres at 100 %", ("difference", "residual")),
    _Spec("reference_inputs", bool, False, "the GP sees x^A_t", ("difference",)),
    _Spec("correction", str, "force", "model correction", ("residual",), ("force", "none")),
    _Spec("plots", bool, True, "write figures", _ALL),
)


def _stand_in_parser():
    parser = argparse.ArgumentParser(prog="learn")
    options.add_option_flags(parser, _STAND_IN, _ALL)
    return parser


def _given(*argv):
    return options.given_options(_stand_in_parser().parse_args(argv), _STAND_IN)


def test_generated_flags_pass_on_only_the_options_given():
    assert _given() == {}
    assert _given("--n-centres", "30", "--cma-sigma", "0.5", "--correction", "none") == {
        "n_centres": 30,
        "cma_sigma": 0.5,
        "correction": "none",
    }
    assert _given("--no-cma-anchor", "--reference-inputs", "--no-plots") == {
        "cma_anchor": False,
        "reference_inputs": True,
        "plots": False,
    }


def test_irregular_flags_of_0_1_0_are_aliases():
    assert _given("--confirm", "2") == _given("--confirm-rollouts", "2") == {"confirm_rollouts": 2}
    assert _given("--plain-cma") == _given("--no-cma-anchor") == {"cma_anchor": False}
    assert options.flags(_STAND_IN[1]) == ("--confirm-rollouts", "--confirm")


@pytest.mark.parametrize(
    "argv", [["--correction", "held"], ["--n-centres", "many"], ["--cma-sigma", "wide"]]
)
def test_generated_flags_reject_a_bad_value_as_a_usage_error(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        _stand_in_parser().parse_args(argv)
    assert exc.value.code == 2
    assert argv[0] in capsys.readouterr().err


def test_generated_help_says_what_a_value_means_whom_it_applies_to_and_its_default():
    text = " ".join(_stand_in_parser().format_help().split())
    assert "--n-centres N RBF centres of the policy; 0 = automatic (default: 0)" in text
    assert "--cma-sigma X initial CMA-ES step size [difference, residual only] (default: 1.0)" in (
        text
    )
    assert "--no-cma-anchor, --plain-cma anchor half the centres at 100 % [difference," in text
    on = "(default: off, this flag turns it on)"
    assert f"--reference-inputs the GP sees x^A_t [difference only] {on}" in text
    assert "--correction {force,none} model correction [residual only] (default: force)" in text
    assert "--no-plots write figures (default: on, this flag turns it off)" in text


# ---- the learn and benchmark commands on the real option specifications ------------

_FLAGS_OF_0_1_0 = [
    (["--max-rollouts", "3"], "max_rollouts", 3),
    (["--confirm", "2"], "confirm_rollouts", 2),
    (["--initial-rollouts", "2"], "initial_rollouts", 2),
    (["--n-centres", "30"], "n_centres", 30),
    (["--policy-iterations", "5"], "policy_iterations", 5),
    (["--gp-restarts", "0"], "gp_restarts", 0),
    (["--gp-iterations", "50"], "gp_iterations", 50),
    (["--inducing-inputs", "300"], "inducing_inputs", 300),
    (["--cma-popsize", "8"], "cma_popsize", 8),
    (["--cma-generations", "20"], "cma_generations", 20),
    (["--cma-refine-iterations", "0"], "cma_refine_iterations", 0),
    (["--cma-sigma", "0.5"], "cma_sigma", 0.5),
    (["--plain-cma"], "cma_anchor", False),
    (["--residual-moments", "unscented"], "residual_moments", "unscented"),
    (["--correction", "none"], "correction", "none"),
    (["--no-replan"], "replan", False),
    (["--replan-select", "predicted"], "replan_select", "predicted"),
    (["--reference-inputs"], "reference_inputs", True),
    (["--no-plots"], "plots", False),
]


@pytest.mark.parametrize(("argv", "name", "value"), _FLAGS_OF_0_1_0, ids=lambda a: str(a))
def test_learn_keeps_every_flag_of_0_1_0(argv, name, value):
    from simpilco.learners.config import option_specs

    args = cli.build_parser(("learn",)).parse_args(["learn", *argv])
    assert options.given_options(args, option_specs()) == {name: value}


def test_learn_has_one_flag_per_option_with_its_meaning_and_default(capsys):
    from simpilco.learners.config import option_specs

    assert cli.main(["learn", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "see LearnerConfig" not in text
    for spec in option_specs():
        assert options.flags(spec)[0] in text
        assert spec.help.split()[0] in text
    assert "(default: 0)" in text and "[residual only]" in text


def test_an_option_of_another_learner_is_an_error_only_when_given(tmp_path, capsys):
    out = tmp_path / "never"
    argv = ["learn", "--learner", "pilco", "--correction", "none", "--out", str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "correction" in err and "residual" in err
    assert "Traceback" not in err
    assert not out.exists()
    args = cli.build_parser(("learn",)).parse_args(["learn", "--learner", "pilco"])
    assert "correction" not in vars(args)


def test_benchmark_learner_options_are_checked_against_the_learn_options(tmp_path, capsys):
    out = tmp_path / "b"
    assert cli.main(["benchmark", "--out", str(out), "--learner-option", "nope=1"]) == 2
    err = capsys.readouterr().err
    assert "--learner-option 'nope' is not a learner option the benchmark can set; choose" in err
    assert "cma_sigma" in err and "n_centres" in err
    assert not out.exists()
