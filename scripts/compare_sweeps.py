#!/usr/bin/python3
"""Compares eval-model in-plane sweeps (docs/MODEL.md, "Session 19") run on the same queries.

For each run folder (eval-model --out, holding queries.csv) and set: top-1 < 20 deg per sweep angle, the range and
mean of that curve, the angle search's hit rate (its angle undoes the query's in-plane angle within 12 deg; needs
the angle_search_deg column) and the queries lost / won against the base run.

Usage: scripts/compare_sweeps.py BASE_OUT RUN_OUT [RUN_OUT ...]
"""

import collections
import csv
import math
import sys


def load(folder):
    rows = {}
    with open(folder + "/queries.csv") as f:
        for r in csv.DictReader(f):
            if r["distribution"] == "sweep":
                rows[(r["set"], r["object"], r["query"], r["sweep_angle_deg"])] = r
    return rows


def success(r):
    return float(r["top1_view_err_deg"]) < 20


def search_hit(r):
    value = r.get("angle_search_deg", "")
    if value in ("", "nan"):
        return False
    # The crop that undoes the query's in-plane angle is turned by minus that angle.
    undo = -float(r["inplane_deg"]) % 360
    return abs((float(value) - undo + 180) % 360 - 180) < 12


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    base = load(argv[1])
    for folder in argv[2:]:
        run = load(folder)
        keys = [k for k in run if k in base]
        if not keys:
            sys.exit(f"{folder}: no sweep query in common with {argv[1]}")
        for name in sorted({k[0] for k in keys}):
            in_set = [k for k in keys if k[0] == name]
            per_angle = collections.defaultdict(list)
            for k in in_set:
                per_angle[float(k[3])].append(success(run[k]))
            curve = [100.0 * sum(v) / len(v) for _, v in sorted(per_angle.items())]
            hit = 100.0 * sum(search_hit(run[k]) for k in in_set) / len(in_set)
            lost = sum(success(base[k]) and not success(run[k]) for k in in_set)
            won = sum(success(run[k]) and not success(base[k]) for k in in_set)
            print(f"{folder} {name}: {' '.join(f'{v:.0f}' for v in curve)}  range {max(curve) - min(curve):.1f}"
                  f"  mean {sum(curve) / len(curve):.1f}  hit {hit:.1f} %  lost / won {lost} / {won}"
                  f"  ({len(in_set)} queries)")


if __name__ == "__main__":
    main(sys.argv)
