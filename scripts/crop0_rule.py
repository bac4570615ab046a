#!/usr/bin/python3
"""What keeping crop 0 only when the angle search's angle lies within DEG of 0 would give (docs/MODEL.md, "Session 19").

The angle search does not depend on crop 0, so this rule gives, for each query, exactly the result of one of two
eval-model runs on the same queries: the default's (angle_search_keep_crop0 true) where the search chose an angle
within DEG of 0, the run with --angle-search-keep-crop0 false elsewhere. Prints, per set, the sweep curves
(top-1 < 20 deg per angle, range, mean) and, for the uniform and upright queries, top-1 < 20 deg and AR_MSPD
(thresholds 5, 10, ..., 50 px, as eval-model's 640 x 480 queries) of the three.

Usage: scripts/crop0_rule.py DEFAULT_OUT CROP0_OFF_OUT [DEG, default 22.5]
"""

import collections
import csv
import sys


def load(folder):
    rows = collections.OrderedDict()
    with open(folder + "/queries.csv") as f:
        for r in csv.DictReader(f):
            rows[(r["set"], r["object"], r["distribution"], r["query"], r["sweep_angle_deg"], r["condition"])] = r
    return rows


def success(r):
    return float(r["top1_view_err_deg"]) < 20


def ar_mspd(rows):
    thresholds = [5 * i for i in range(1, 11)]
    return sum(sum(float(r["mspd_px"]) < t for t in thresholds) / len(thresholds) for r in rows) / len(rows)


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    default, off = load(argv[1]), load(argv[2])
    deg = float(argv[3]) if len(argv) > 3 else 22.5
    if default.keys() != off.keys():
        sys.exit("the two runs hold different queries")

    def near_zero(r):
        angle = float(r["angle_search_deg"]) % 360
        return min(angle, 360 - angle) <= deg + 1e-6

    rule = {k: (default[k] if near_zero(off[k]) else off[k]) for k in default}
    runs = (("default", default), ("crop 0 off", off), (f"crop 0 within {deg:g} deg", rule))
    print(f"crop 0 kept for {sum(near_zero(r) for r in off.values())} of {len(off)} queries")
    groups = collections.defaultdict(list)
    for k in default:
        groups[(k[0], k[2])].append(k)
    for (name, distribution), keys in sorted(groups.items()):
        if distribution == "sweep":
            per_angle = collections.defaultdict(list)
            for k in keys:
                per_angle[float(k[4])].append(k)
            for label, rows in runs:
                curve = [100.0 * sum(success(rows[k]) for k in v) / len(v) for _, v in sorted(per_angle.items())]
                print(f"{name} sweep, {label}: {' '.join(f'{v:.0f}' for v in curve)}"
                      f"  range {max(curve) - min(curve):.1f}  mean {sum(curve) / len(curve):.1f}")
        else:
            cells = []
            for label, rows in runs:
                chosen = [rows[k] for k in keys]
                cells.append(f"{label} {100.0 * sum(map(success, chosen)) / len(chosen):.1f} % {ar_mspd(chosen):.3f}")
            print(f"{name} {distribution} ({len(keys)} queries): " + ", ".join(cells))


if __name__ == "__main__":
    main(sys.argv)
