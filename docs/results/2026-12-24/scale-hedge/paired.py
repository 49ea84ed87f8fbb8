"""Paired relocalisation of two runs on the same trials: python paired.py A.csv.gz CELL|- B.csv.gz [CELL]."""
import csv, gzip, json, sys, statistics as st
def rows(path, cell=None):
    op = gzip.open if path.endswith(".gz") else open
    with op(path, "rt") as f:
        if path.endswith(".jsonl"):
            out = [json.loads(l) for l in f]
        else:
            out = list(csv.DictReader(f))
    out = [r for r in out if r.get("navigator") == "ours" and (cell is None or r.get("cell") == cell)]
    return {int(r["trial"]): r for r in out}
def num(v):
    try: return float(v)
    except (TypeError, ValueError): return None
a = rows(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] != "-" else None)
b = rows(sys.argv[3], sys.argv[4] if len(sys.argv) > 4 else None)
common = sorted(set(a) & set(b))
ra = [num(a[i].get("relocalise_s")) for i in common]; rb = [num(b[i].get("relocalise_s")) for i in common]
pairs = [(x, y) for x, y in zip(ra, rb) if x is not None and y is not None]
same = sum(1 for x, y in pairs if x == y)
print("trials", len(common), "both relocalised", len(pairs), "same", same)
print("median A", st.median(x for x, _ in pairs), "median B", st.median(y for _, y in pairs))
print("mean ratio B/A", sum(y for _, y in pairs) / sum(x for x, _ in pairs))
d = sorted(y - x for x, y in pairs); print("median diff", st.median(d))
for k in ("wrong_transitions", "success"):
    print(k, sum(num(a[i].get(k)) or 0 for i in common if a[i].get(k) not in (None, "")) if k != "success" else sum(a[i].get(k) in ("True", True) for i in common),
          sum(num(b[i].get(k)) or 0 for i in common if b[i].get(k) not in (None, "")) if k != "success" else sum(b[i].get(k) in ("True", True) for i in common))
