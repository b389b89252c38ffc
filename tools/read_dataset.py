#!/usr/bin/env python3
"""Reads a FlashPlan dataset with the `safetensors` package and numpy, and checks its shapes.

    pip install safetensors numpy
    python3 tools/read_dataset.py DIR
"""
import json
import sys
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file

d = Path(sys.argv[1])
t = load_file(str(d / "dataset.safetensors"))
meta = json.loads((d / "meta.json").read_text())
n = t["id"].shape[0]
expected = {"context": (n, 8, 7), "grid": (n, 64, 64), "s": (n, 8), "q": (n, 8, 7), "feasible": (n,),
            "q_init": (n, 7), "q_goal": (n, 7), "boxes": (n, 6, 6), "box_count": (n,), "split": (n,)}
if "obstacles" in t:  # rotated boxes, cylinders, capsules, spheres (random-primitives-v1)
    expected.update({"obstacles": (n, 6, 11), "obstacle_count": (n,)})
for k, shape in expected.items():
    assert t[k].shape == shape, (k, t[k].shape, shape)
assert n == meta["counts"]["samples"]
f = t["feasible"] > 0.5
assert np.all(t["s"][:, 0] == 0) and np.all(t["s"][f, -1] == 1), "s_1 = 0, s_N = 1"
assert np.allclose(t["q"][f, -1], t["q_goal"][f], atol=1e-6), "feasible paths end at q_goal"
assert np.allclose(t["q"][:, 0], t["q_init"], atol=1e-6), "paths start at q_init"
print(f"{n} samples, feasible {f.mean():.3f}, splits {np.bincount(t['split'])}, grid occupancy {t['grid'].mean():.3f}")
