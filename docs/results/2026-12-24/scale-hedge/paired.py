"""Paired relocalisation of two runs on the same trials (ours only).

python paired.py A.csv.gz CELL|- B.csv.gz [CELL]   (CELL: a sweep's cell name; -: every row of A)
"""

import csv
import gzip
import json
import statistics
import sys


def rows(path: str, cell: str | None) -> dict:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        found = [json.loads(line) for line in f] if path.endswith(".jsonl") else list(csv.DictReader(f))
    ours = [r for r in found if r.get("navigator") == "ours" and (cell is None or r.get("cell") == cell)]
    return {int(r["trial"]): r for r in ours}


def number(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def main() -> int:
    a = rows(sys.argv[1], None if sys.argv[2] == "-" else sys.argv[2])
    b = rows(sys.argv[3], sys.argv[4] if len(sys.argv) > 4 else None)
    common = sorted(set(a) & set(b))
    pairs = [(number(a[i].get("relocalise_s")), number(b[i].get("relocalise_s"))) for i in common]
    pairs = [(x, y) for x, y in pairs if x is not None and y is not None]
    print("trials", len(common), "both relocalised", len(pairs), "same", sum(x == y for x, y in pairs))
    print("median A", statistics.median(x for x, _ in pairs), "median B", statistics.median(y for _, y in pairs))
    print("mean ratio B/A", sum(y for _, y in pairs) / sum(x for x, _ in pairs))
    print("median diff", statistics.median(y - x for x, y in pairs))
    print("wrong_transitions", sum(number(a[i].get("wrong_transitions")) or 0 for i in common),
          sum(number(b[i].get("wrong_transitions")) or 0 for i in common))
    print("success", sum(a[i].get("success") in ("True", True) for i in common),
          sum(b[i].get("success") in ("True", True) for i in common))
    return 0


if __name__ == "__main__":
    sys.exit(main())
