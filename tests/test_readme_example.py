"""The README's Python API example runs as written.

The example is the first ```python block under the README's "Python API"
heading. It is executed as a script in a fresh temporary directory, so the
run directory it writes (a relative path) lands there.
"""

import runpy
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
HEADING = "## Python API"


def api_example(text: str) -> str:
    """The first ```python block after the "Python API" heading of ``text``."""
    _, found, section = text.partition(HEADING + "\n")
    if not found:
        raise LookupError(f"the README has no {HEADING!r} heading")
    _, found, rest = section.partition("```python\n")
    if not found:
        raise LookupError(f"no ```python block under {HEADING!r}")
    code, found, _ = rest.partition("\n```")
    if not found:
        raise LookupError(f"the ```python block under {HEADING!r} is not closed")
    return code + "\n"


def test_api_example_is_found_and_only_that_block():
    text = "intro\n```python\nno = 1\n```\n## Python API\nsee\n```python\nyes = 2\n```\n"
    assert api_example(text) == "yes = 2\n"
    with pytest.raises(LookupError):
        api_example("```python\nx = 1\n```\n")


def test_readme_api_example_runs(tmp_path, monkeypatch, capsys):
    code = api_example(README.read_text())
    script = tmp_path / "readme_example.py"
    script.write_text(code)
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(script), run_name="__main__")
    printed = capsys.readouterr().out
    assert printed.strip(), "the example prints what it learned"
    assert (tmp_path / "runs").is_dir(), "the example writes its run directory under runs/"


def systems_table(text: str) -> dict[str, list[str]]:
    """The rows of the table under the README's "Systems" heading: name -> cells."""
    _, found, section = text.partition("## Systems\n")
    if not found:
        raise LookupError("the README has no '## Systems' heading")
    section = section.partition("\n## ")[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `"):
            name, *cells = (c.strip() for c in line.strip().strip("|").split("|"))
            rows[name.strip("`")] = cells
    return rows


def test_the_systems_table_states_each_named_systems_own_parameters():
    from simpilco.systems.registry import NAMED

    rows = systems_table(README.read_text())
    assert set(rows) <= set(NAMED), set(rows) - set(NAMED)
    assert {"pendulum-spring/k100", "cartpole-band/k25"} <= set(rows)
    for name, cells in rows.items():
        config = NAMED[name]
        k, u_max, dt, duration = cells[:4]
        assert float(k) == config.k, name
        assert float(u_max.split()[0]) == config.u_max, name
        assert float(dt) == config.dt, name
        assert float(duration) == config.duration, name
