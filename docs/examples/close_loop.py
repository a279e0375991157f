"""Close the loop of a qsweep design from its plant.json and controller.json
with python-control, and check it against the design's responses.csv.

    python3 docs/examples/close_loop.py results/mass_spring/design

The plant's input is d - u (u is the controller's compensating action), the
controller reads the measured outputs plus their sensor noises, and a pair
`IN->OUT` is OUT's response to a unit step in IN, where a measured output's
entry is y + n (docs/conventions.md §1, §11).
"""
import csv
import json
import sys

import control as ct
import numpy as np

design = sys.argv[1] if len(sys.argv) > 1 else "results/mass_spring/design"
P = json.load(open(f"{design}/plant.json"))
K = json.load(open(f"{design}/controller.json"))
h = P["sample_time"]


def numbered(base, count):
    return [base] if count == 1 else [f"{base}{i}" for i in range(1, count + 1)]


u = P["inputs"]                      # actuators: u, or u1, u2, ...
d = numbered("d", len(u))            # load steps at the actuators
n = numbered("n", len(P["measured"]))  # sensor noises on the measured outputs
meas = [f"{y}+{nk}" for y, nk in zip(P["measured"], n)]

plant = ct.ss(P["a"], P["b"], P["c"], P["d"], h,
              inputs=[f"v_{ui}" for ui in u], outputs=P["outputs"], name="plant")
ctrl = ct.ss(K["a"], K["b"], K["c"], K["d"], h,
             inputs=meas, outputs=u, name="controller")
# v = d - u at each actuator; the controller reads y + n
junctions = [ct.summing_junction([di, f"-{ui}"], f"v_{ui}") for di, ui in zip(d, u)]
junctions += [ct.summing_junction([y, nk], m) for y, nk, m in zip(P["measured"], n, meas)]
z = u + [meas[P["measured"].index(y)] if y in P["measured"] else y for y in P["outputs"]]
loop = ct.interconnect([plant, ctrl] + junctions, inplist=d + n, outlist=z)

rows = list(csv.DictReader(open(f"{design}/responses.csv")))
t = np.arange(len(rows)) * h
step = ct.step_response(loop, T=t)
worst = 0.0
for i, w in enumerate(d + n):
    for j, out in enumerate(u + P["outputs"]):
        pair = f"{w}->{out}"
        if pair not in rows[0]:
            continue  # an unbounded pair has no column
        got = step.outputs[j, i, :]
        want = np.array([float(r[pair]) for r in rows])
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1))))
print(f"{design}: largest difference from responses.csv {worst:.1e} (relative)")
sys.exit(0 if worst < 1e-8 else 1)
