#!/usr/bin/env python3
"""Writes weapon-target assignment instances drawn like the public ones of Andersen,
Pavlikov and Toffolo (2022): W weapons, T = 2W targets, mu units per weapon, target values
uniform integers in 1..100, kill probabilities uniform in (0, 1), every pair given.

They are new draws of the benchmark's distribution, to try solver settings on without
touching the evaluation instances in ../shared/wta/.

    scripts/wta-like.py OUT_DIR W MU SEED [SEED ...]
writes OUT_DIR/wtalike_{W}x{T}x{MU}_s{SEED}.txt in the public files' format.
"""
import os
import random
import sys


def main() -> None:
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    out, w, mu = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    t = 2 * w
    os.makedirs(out, exist_ok=True)
    for seed in map(int, sys.argv[4:]):
        rng = random.Random(seed)
        lines = [f"{w} {t} {mu}"]
        lines += [f"{rng.randint(1, 100)}" for _ in range(t)]
        lines += [
            f"{i} {j} {max(rng.random(), 1e-6):.12f}" for i in range(w) for j in range(t)
        ]
        path = os.path.join(out, f"wtalike_{w}x{t}x{mu}_s{seed}.txt")
        with open(path, "w") as f:
            f.write("\n".join(lines) + "\n")
        print(path)


if __name__ == "__main__":
    main()
