#!/usr/bin/env python3
"""How far the colloids of a lattice run drift from their sites, and the drift by thirds.

Usage: python3 docs/scripts/lattice_disorder.py BOX_LENGTH RUN_DIR...
Each RUN_DIR must hold colloid.csv (`marble export RUN_DIR --format csv`). Prints, per run,
the rms displacement of the colloids from their starting sites in the frame of their centre
of mass at 1/3, 2/3 and the end of the run, and D = kT<v_x - u_x>/F_x (kT = 1, F from
scene.toml) over each third, averaged over the colloids.
"""
import csv
import math
import re
import sys

box = float(sys.argv[1])
for run in sys.argv[2:]:
    force = float(re.search(r"external_force = \[([-0-9.e]+)", open(f"{run}/scene.toml").read()).group(1))
    frames = {}
    for r in csv.DictReader(open(f"{run}/colloid.csv")):
        frames.setdefault(int(r["step"]), {})[int(r["colloid"])] = r
    steps = sorted(frames)
    n_c = len(frames[steps[0]])
    first = frames[steps[0]]
    prev = {k: [float(first[k][a]) for a in "xyz"] for k in range(n_c)}
    unwrapped = {k: list(prev[k]) for k in range(n_c)}
    start = {k: list(prev[k]) for k in range(n_c)}
    disorder, drift = [], []
    for st in steps:
        f = frames[st]
        disp = []
        for k in range(n_c):
            p = [float(f[k][a]) for a in "xyz"]
            for a in range(3):
                d = p[a] - prev[k][a]
                d -= box * round(d / box)
                unwrapped[k][a] += d
            prev[k] = p
            disp.append([unwrapped[k][a] - start[k][a] for a in range(3)])
        cm = [sum(d[a] for d in disp) / n_c for a in range(3)]
        disorder.append(math.sqrt(sum(sum((d[a] - cm[a]) ** 2 for a in range(3)) for d in disp) / n_c))
        drift.append(sum(float(f[k]["vx"]) - float(f[k]["ux"]) for k in range(n_c)) / n_c)
    third = len(steps) // 3
    d = [sum(drift[i * third:(i + 1) * third]) / third / force for i in range(3)]
    print(f"{run}: rms displacement from the sites at 1/3, 2/3, end: "
          f"{disorder[third]:.2f} {disorder[2 * third]:.2f} {disorder[-1]:.2f} σ; "
          f"D by thirds: {d[0]:.5f} {d[1]:.5f} {d[2]:.5f} σ²/τ")
