"""Rollouts to success and wall time of a learner over several seeds; prints JSON.

Each seed is an independent run in its own run directory (under --out),
one after the other in this process, with JAX's persistent compilation
cache on (as for a user's repeated runs). The first run of a shape pays
the compilation; ``wall_seconds`` of every run is reported, with the
median over seeds.

Example::

    python perf/learners.py --system pendulum-spring/k100 --learner difference --seeds 5
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import simpilco.engine  # noqa: F401  (float64)
from simpilco.learners import learn


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="pendulum-spring/k100")
    parser.add_argument("--learner", default="difference")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--max-rollouts", type=int, default=15)
    parser.add_argument("--out", type=Path, default=None, help="keep the run directories here")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="simpilco-bench-"))
    runs = []
    started = time.perf_counter()
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        run_dir = out / f"{args.learner}-{args.system.replace('/', '-')}-seed{seed}"
        shutil.rmtree(run_dir, ignore_errors=True)
        result = learn(args.system, args.learner, seed, run_dir, quiet=True, plots=False,
                       max_rollouts=args.max_rollouts)  # fmt: skip
        runs.append(result.summary)
    to_success = [r["rollouts_to_success"] for r in runs]
    report = {
        "system": args.system,
        "learner": args.learner,
        "seeds": args.seeds,
        "max_rollouts": args.max_rollouts,
        "success_rate": sum(r["success"] for r in runs) / len(runs),
        "rollouts_to_success": to_success,
        "median_rollouts_to_success": _median(to_success),
        "median_learning_iterations": _median([r["learning_iterations"] for r in runs]),
        "wall_seconds": [round(r["wall_seconds"], 1) for r in runs],
        "median_wall_seconds": round(statistics.median(r["wall_seconds"] for r in runs), 1),
        "median_gp_seconds": round(statistics.median(r["gp_seconds"] for r in runs), 1),
        "median_policy_seconds": round(statistics.median(r["policy_seconds"] for r in runs), 1),
        "total_seconds": round(time.perf_counter() - started, 1),
        "machine": f"{platform.processor() or platform.machine()}, {platform.python_version()}",
        "run_dirs": str(out),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
