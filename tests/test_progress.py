"""The progress reporter: what it says about compilation."""

import io

import jax
import jax.numpy as jnp
from rich.console import Console

from simpilco.learners.compile_watch import CompileWatch
from simpilco.learners.progress import Reporter


class _Recording(Reporter):
    def __init__(self):
        super().__init__(quiet=False)
        self.console = Console(file=io.StringIO(), width=200)
        self.events = []

    def compiling(self, program):
        self.events.append(("compiling", program))
        super().compiling(program)

    def compiled(self, program, seconds):
        self.events.append(("compiled", program, seconds))
        super().compiled(program, seconds)


def test_a_compilation_is_announced_before_it_runs_and_timed_after():
    reporter = _Recording()

    def fresh_program(x):
        return jnp.sin(x) * 3.0 + x.sum()

    x = jnp.arange(7.0)
    with CompileWatch(reporter):
        jax.jit(fresh_program)(x).block_until_ready()
    seen = len(reporter.events)
    jax.jit(lambda y: fresh_program(y) + 1.0)(x).block_until_ready()  # after the watch
    assert len(reporter.events) == seen
    kinds = [e[0] for e in reporter.events]
    assert kinds == ["compiling", "compiled"] * (len(kinds) // 2) and kinds
    assert any("fresh_program" in e[1] for e in reporter.events)
    finished = [e[2] for e in reporter.events if e[0] == "compiled"]
    assert min(finished) > 0


def test_a_stage_that_compiled_for_long_says_so_at_its_end():
    reporter = _Recording()
    reporter.begin("policy optimisation")
    reporter.compiling("jit(evaluate_policy)")
    reporter.compiled("jit(evaluate_policy)", 4.25)
    reporter.compiled("jit(small)", 0.1)
    reporter.end()
    out = reporter.console.file.getvalue()
    assert (
        "compiled or read from the cache 2 program(s) in 4.3 s "
        "(jit(evaluate_policy) 4.2 s, jit(small) 0.1 s)"
    ) in out
    reporter.begin("GP training")
    reporter.compiled("jit(tiny)", 0.2)
    reporter.end()
    assert "tiny" not in reporter.console.file.getvalue()
