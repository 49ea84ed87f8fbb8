"""The rows of a short sweep against the same cells and trials of a longer one, timing fields aside.

Usage, from the repository root: python docs/results/2026-12-22/compare_rows.py LONG/trials.jsonl SHORT/trials.jsonl
"""

import json
import sys

from sim.mission import untimed


def key(row: dict) -> tuple:
    return row["cell"], row["trial"], row["navigator"]


def main(long_path: str, short_path: str) -> int:
    with open(long_path) as f:
        long_rows = {key(r): untimed(r) for r in map(json.loads, f)}
    with open(short_path) as f:
        short_rows = [untimed(r) for r in map(json.loads, f)]
    different = [key(r) for r in short_rows if long_rows.get(key(r)) != r]
    print(f"{len(short_rows)} rows of {short_path}: {len(short_rows) - len(different)} identical in {long_path} "
          f"({len(long_rows)} rows), {len(different)} different {different[:5]}")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
