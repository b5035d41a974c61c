"""What every timing script prints: its results as JSON, with the machine they ran on."""

from __future__ import annotations

import json

from simpilco.experiments.machine import machine_info


def print_results(results: dict) -> None:
    """Print ``results`` plus ``machine`` (:func:`~simpilco.experiments.machine.machine_info`:
    processor, versions, commit) as indented JSON on stdout."""
    print(json.dumps({**results, "machine": machine_info()}, indent=1))
