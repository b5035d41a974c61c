"""The programs a learning run compiles, and those it compiles more than once.

A jitted program is compiled on its first call in a process. It is compiled
again when the same computation reaches XLA a second time: a new jitted
closure of it, or its in-memory cache freed. With the persistent cache on,
such a second compilation is a read of the cache; without it, the whole
compile time again. This script runs :func:`simpilco.learners.learn` with a
new, empty persistent cache that keeps every program (its minimum compile
time set to 0 s), so a cache hit during the run is a program the run had
compiled before. Printed: the programs compiled or read (JAX times both as
one compilation) and their seconds; for the ten function names that took
the most, how many programs and seconds; each program read back from the
cache (compiled again) by its module's name (``jit_`` and the function's),
with its count; and the run's wall time.

.. code-block:: bash

    python perf/compile_count.py --system pendulum-spring/k100 --learner residual --max-rollouts 2
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import re
import tempfile
import time
from pathlib import Path

import jax
from _output import print_results

from simpilco.learners import learn
from simpilco.learners.cache import enable_compilation_cache
from simpilco.learners.compile_watch import compilations

_HIT = re.compile(r"Persistent compilation cache hit for '([^']+)'")


class _Hits(logging.Handler):
    """Counts JAX's log lines of persistent-cache hits, by program name."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.names: collections.Counter[str] = collections.Counter()

    def emit(self, record: logging.LogRecord) -> None:
        found = _HIT.match(record.getMessage())
        if found:
            self.names[found.group(1)] += 1


def count_compilations(system: str, learner: str, seed: int, options: dict) -> dict:
    """The module docstring's figures for one run of ``learner`` on ``system``."""
    with tempfile.TemporaryDirectory() as folder, compilations() as compiles:
        os.environ["SIMPILCO_JAX_CACHE"] = str(Path(folder) / "cache")
        enable_compilation_cache()
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        hits = _Hits()
        compiler_log = logging.getLogger("jax._src.compiler")
        compiler_log.addHandler(hits)
        compiler_log.setLevel(logging.DEBUG)
        clock = time.perf_counter()
        result = learn(system, learner, seed, Path(folder) / "run", quiet=True, **options)
        wall = time.perf_counter() - clock
    seconds_by_name: collections.Counter[str] = collections.Counter()
    count_by_name: collections.Counter[str] = collections.Counter()
    for name, seconds in compiles:
        seconds_by_name[name] += seconds
        count_by_name[name] += 1
    return {
        "system": system,
        "learner": learner,
        "seed": seed,
        "options": options,
        "rollouts": result.summary["rollouts"],
        "wall_seconds": round(wall, 1),
        "programs_compiled": len(compiles),
        "compile_seconds": round(sum(seconds_by_name.values()), 1),
        "programs_and_seconds_by_name": {
            name: [count_by_name[name], round(seconds, 1)]
            for name, seconds in seconds_by_name.most_common(10)
        },
        "programs_compiled_again": sum(hits.names.values()),
        "compiled_again_by_name": dict(hits.names.most_common()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="pendulum-spring/k100")
    parser.add_argument("--learner", default="residual")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-rollouts", type=int, default=2)
    args = parser.parse_args()
    options = {"max_rollouts": args.max_rollouts, "plots": False}
    print_results(count_compilations(args.system, args.learner, args.seed, options))


if __name__ == "__main__":
    main()
