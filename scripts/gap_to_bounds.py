#!/usr/bin/env python3
"""Gaps of one run's solves to the exact solver's bounds in another run of the same instances.

    python3 scripts/gap_to_bounds.py results/large/<run>/jobs.jsonl results/large-vlsn/<run>/jobs.jsonl [BOUNDS]

For a method re-measured without the hour of exact solves (experiments/large-vlsn.toml): per
scale, distance model and method of the second run, the gap to exact's upper bound (its proven
optimum where it proved one) in the first, in percent of that bound, mean (max), beside the
same method's gap in the first run. Greedy, deterministic, must agree in both runs: that
checks that the instances are the same. BOUNDS, a folder of longer exact solves of some of the
instances (solution files named `{uavs}x{targets}-{distance model}-s{seed}.exact.json`, as in
results/large-bounds/), lowers the bound where theirs is lower, for both columns. Standard
library only.
"""

import json
import os
import re
import statistics
import sys

EXTRA = re.compile(r"(\d+)x(\d+)-(sequential|from-start)-s(\d+)\.exact\.json")


def upper_bound(solve):
    """Exact's upper bound, or its proven optimum where it records none."""
    return solve["upper_bound"] if solve.get("upper_bound") is not None else solve["effectiveness"]


def extra_bounds(folder):
    """Upper bounds of longer exact solves, by (uavs, targets, distance model, seed)."""
    bounds = {}
    for name in sorted(os.listdir(folder)):
        m = EXTRA.fullmatch(name)
        if not m:
            continue
        with open(os.path.join(folder, name)) as f:
            bounds[(int(m[1]), int(m[2]), m[3], int(m[4]))] = upper_bound(json.load(f))
    if not bounds:
        sys.exit(f"{folder}: no file named like 500x100-sequential-s5007.exact.json")
    return bounds


def solves(path):
    with open(path) as f:
        return [r for r in map(json.loads, filter(str.strip, f)) if r["kind"] == "solve"]


def main(reference, measured, extra):
    bound, before, greedy = {}, {}, {}
    for r in solves(reference):
        key = r["instance"]
        if r["method"] == "exact":
            bound[key] = upper_bound(r)
        elif r["method"] == "greedy":
            greedy[key] = r["effectiveness"]
        before[(key, r["method"])] = r["effectiveness"]
    cells = {}
    for r in solves(measured):
        key, method = r["instance"], r["method"]
        if key not in bound:
            sys.exit(f"{measured}: instance {key} has no exact solve in {reference}")
        if method == "greedy":
            if abs(r["effectiveness"] - greedy[key]) > 1e-9 * abs(greedy[key]):
                sys.exit(f"greedy differs on {key}: not the same instances")
            continue
        ub = bound[key]
        ub = min(ub, extra.get((r["uavs"], r["targets"], r["distance_model"], r["seed"]), ub))
        gap = lambda e: 100 * (ub - e) / ub
        old = before.get((key, method))
        cell = cells.setdefault((r["uavs"], r["targets"], r["distance_model"], method), [])
        cell.append((gap(r["effectiveness"]), None if old is None else gap(old), r["seed"], r["seconds"]))
    print("| scale | model | method | gap % mean (max) | in the reference run | worst seed | time |")
    print("|---|---|---|---|---|---|---|")
    for (u, t, model, method), rows in sorted(cells.items()):
        now = [g for g, _, _, _ in rows]
        old = [g for _, g, _, _ in rows if g is not None]
        was = f"{statistics.mean(old):.4f} ({max(old):.4f})" if old else "-"
        worst = max(rows)[2]
        secs = [s for _, _, _, s in rows]
        print(
            f"| {u}x{t} | {model} | {method} | {statistics.mean(now):.4f} ({max(now):.4f}) "
            f"| {was} | {worst} | {min(secs):.2f}-{max(secs):.2f} s |"
        )


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], extra_bounds(sys.argv[3]) if len(sys.argv) == 4 else {})
