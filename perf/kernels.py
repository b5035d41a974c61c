"""Kernels one ``J + dJ`` of a ``residual`` iteration executes, counted in its compiled program.

On this 2-core machine a ``J + dJ`` of the cart-pole's corrected model runs
a few hundred thousand kernels on arrays of 4 to 10 elements, and its time
follows their number more than the arithmetic. The count is exact and does
not drift with the machine, so it measures a change that a timing on a
loaded or noisy machine cannot. The script rebuilds iteration ``i`` of a run
from its files (as ``perf/replan_profile.py`` does) and, for the two
objectives of its policy search (the corrected model with the GP, which the
L-BFGS runs descend, and without it, which the continuation descends),
prints the compile seconds, the median milliseconds of an evaluation, ``J``
and the kernels executed per evaluation: every instruction of the optimised
HLO that is not free (parameters, constants, tuples, bitcasts), each loop
body counted as often as its known trip count runs it.

.. code-block:: bash

    SIMPILCO_JAX_CACHE=off python perf/kernels.py RUN --rollouts 1
"""

from __future__ import annotations

import re
import time

import jax
import numpy as np
from _output import print_results
from _replay import iterations, replay_arguments, residual_run

from simpilco.engine import evaluate_policy
from simpilco.learners.progress import Reporter
from simpilco.learners.refinement import simplified_propagation

_FREE = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast"}
_HEADER = re.compile(r"^(ENTRY )?%([\w.\-]+) \(.*\{\s*$")
_INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%[\w.\-]+ = .*? ([a-z][\w\-]*)\(")


def executed_kernels(hlo_text: str) -> int:
    """Kernels one execution of the optimised HLO module ``hlo_text`` runs (module docstring)."""
    computations: dict[str, list[tuple[str, str]]] = {}
    entry = current = None
    for line in hlo_text.splitlines():
        if header := _HEADER.match(line):
            current = header.group(2)
            computations[current] = []
            entry = current if header.group(1) else entry
        elif line.startswith("}"):
            current = None
        elif current is not None and (instruction := _INSTRUCTION.match(line)):
            computations[current].append((instruction.group(1), line))

    def count(name: str) -> int:
        total = 0
        for opcode, line in computations[name]:
            if opcode in _FREE:
                continue
            total += 1
            if opcode == "while":
                trips = re.search(r'"known_trip_count":\{"n":"(\d+)"', line)
                body = re.search(r"body=%([\w.\-]+)", line).group(1)
                total += (int(trips.group(1)) if trips else 1) * count(body)
            elif opcode == "call":
                total += sum(count(c) for c in re.findall(r"to_apply=%([\w.\-]+)", line))
        return total

    return count(entry)


def _objective(policy, params, model, cost, init, repeats: int = 21) -> dict:
    """Compile seconds, median milliseconds, ``J`` and kernels of ``J + dJ`` of ``model``."""
    args = (params, model, cost, init)
    clock = time.perf_counter()
    compiled = evaluate_policy.lower(policy, *args).compile()
    compile_s = time.perf_counter() - clock
    J = float(compiled(*args).J)
    seconds = []
    for _ in range(repeats):
        clock = time.perf_counter()
        jax.block_until_ready(compiled(*args).J)
        seconds.append(time.perf_counter() - clock)
    kernels = executed_kernels(compiled.as_text())
    return {
        "J": J,
        "kernels": kernels,
        "kernels_per_step": round(kernels / model.horizon),
        "compile_s": round(compile_s, 1),
        "ms_median": round(1e3 * float(np.median(seconds)), 1),
    }


def main() -> None:
    args = replay_arguments(__doc__.splitlines()[0]).parse_args()
    entries = []
    with residual_run(args.run, Reporter(quiet=True)) as ctx:
        for it in iterations(ctx, [int(i) for i in args.rollouts.split(",")]):
            without = simplified_propagation(it.learned.system, ctx.config.options.residual_moments)
            model = it.learned.model
            entries.append(
                {
                    "rollout": it.index,
                    "gp_points": it.gp_points,
                    "with_gp": _objective(
                        ctx.policy,
                        it.start,
                        model.dynamics(it.gp.dynamics, ctx.angles),
                        ctx.cost,
                        model.init,
                    ),
                    "without_gp": _objective(ctx.policy, it.start, *without),
                }
            )
    print_results({"benchmark": "kernels of J + dJ", "run": str(args.run), "iterations": entries})


if __name__ == "__main__":
    main()
