"""Monte Carlo throughput on Dask: the same samples on a LocalCluster of 1 and of 2 worker
processes, and the ratio (the uncertain crane of examples/tower_crane_uncertain.toml).

    python benchmarks/montecarlo_scaling.py [--samples 40] [--json benchmarks/results/montecarlo_scaling.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

from powervalve.apps.montecarlo import montecarlo

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    scenario = ROOT / "examples" / "tower_crane_uncertain.toml"
    rates = {}
    for workers in (1, 2):
        result = montecarlo(scenario, args.samples, seed=1, workers=workers)
        rates[workers] = result.samples_per_second
        print(f"{workers} worker(s): {result.samples_per_second:.3f} samples/s "
              f"({len(result.rows)} samples in {result.seconds:.1f} s, {result.held} held)")  # fmt: skip
    ratio = rates[2] / rates[1]
    print(f"2 workers / 1 worker: {ratio:.2f}x  (cores: {os.cpu_count()})")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "samples": args.samples, "samples_per_second": {str(k): v for k, v in rates.items()},
            "ratio_2_to_1": ratio, "cpu_count": os.cpu_count(), "machine": platform.platform(),
        }, indent=2) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
