"""Benchmark of instance file reading and writing.

Builds a 12 cameras x 9 candidates x 20,000 points instance (coverage density 0.7,
the size of a 70 MB JSON file) and times, in this run:

- the previous reader and writer (kept below verbatim as ``old_*``: ``json.dumps``
  with indentation of a list of rows; ``json.loads`` then a Python loop over rows);
- the current JSON reader and writer (``coverage_opt.io``: strict parse, rows
  checked at C speed, rows streamed in blocks);
- the ``.npz`` companion format (same fields, no pickle).

Prints the median of ``--repeat`` runs of each, the ratios against the previous
code, and the load average. Usage: python examples/bench_io.py [--repeat N]
[--points N] [--density D]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from coverage_opt.io import load_instance, save_instance
from coverage_opt.model import Instance
from solvers.testing import random_instance

# -- the previous implementation, for the "before" column ---------------------------

def old_instance_to_dict(instance: Instance) -> dict:
    a = instance.coverage
    idx = np.argwhere(a != 0)
    rows = [[int(i), int(k), int(j), float(a[i, k, j])] for i, k, j in idx]
    return {"schema": "coverage-opt/instance@1", "n_cameras": instance.n_cameras,
            "n_candidates": instance.n_candidates, "n_points": instance.n_points,
            "semantics": instance.semantics, "budget": instance.budget,
            "weights": instance.weights.tolist(), "motion_cost": instance.motion_cost.tolist(),
            "coverage": rows, "metadata": instance.metadata}


def old_save(instance: Instance, path) -> None:
    text = json.dumps(old_instance_to_dict(instance), indent=1, allow_nan=False)
    Path(path).write_text(text + "\n")


def old_load(path) -> Instance:
    data = json.loads(Path(path).read_text())
    n_c, n_k, n_p = data["n_cameras"], data["n_candidates"], data["n_points"]
    w = np.array(data["weights"], dtype=float)
    m = np.array(data["motion_cost"], dtype=float)
    rows = data["coverage"]
    a = np.zeros((n_c, n_k, n_p))
    for row in rows:  # the per-row type check of the previous reader
        if (not isinstance(row, list) or len(row) != 4
                or any(isinstance(x, bool) or not isinstance(x, int) for x in row[:3])
                or isinstance(row[3], bool) or not isinstance(row[3], (int, float))):
            raise ValueError(row)
    arr = np.array(rows, dtype=float)
    ijk = arr[:, :3].astype(np.int64)
    vals = arr[:, 3]
    flat = np.ravel_multi_index(ijk.T, (n_c, n_k, n_p))
    _, counts = np.unique(flat, return_counts=True)
    assert not np.any(counts > 1)
    a[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = vals
    return Instance(a, w, m, budget=data["budget"], semantics=data["semantics"],
                    metadata=data["metadata"])


def _median(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--points", type=int, default=20_000)
    ap.add_argument("--density", type=float, default=0.7)
    args = ap.parse_args(argv)

    inst = random_instance(12, 9, args.points, seed=0, density=args.density)
    nnz = int(np.count_nonzero(inst.coverage))
    with tempfile.TemporaryDirectory() as d:
        old_p, new_p, npz_p = (os.path.join(d, n) for n in ("old.json", "new.json", "i.npz"))
        res = {
            "write old json": _median(lambda: old_save(inst, old_p), args.repeat),
            "write new json": _median(lambda: save_instance(inst, new_p), args.repeat),
            "write npz": _median(lambda: save_instance(inst, npz_p), args.repeat),
            "read old json": _median(lambda: old_load(old_p), args.repeat),
            "read new json": _median(lambda: load_instance(new_p), args.repeat),
            "read npz": _median(lambda: load_instance(npz_p), args.repeat),
        }
        sizes = {n: os.path.getsize(p) for n, p in (("old json", old_p), ("new json", new_p),
                                                     ("npz", npz_p))}
        for p in (new_p, npz_p):  # same instance back, bit for bit
            back = load_instance(p)
            assert np.array_equal(back.coverage, inst.coverage)
            assert np.array_equal(back.weights, inst.weights)
    print(f"instance 12 x 9 x {args.points:,}, {nnz:,} non-zeros; median of {args.repeat}")
    print("file sizes: " + ", ".join(f"{k} {v / 1e6:.1f} MB" for k, v in sizes.items()))
    for op in ("write", "read"):
        old = res[f"{op} old json"]
        for kind in ("old json", "new json", "npz"):
            t = res[f"{op} {kind}"]
            print(f"  {op:<5} {kind:<8} {t:8.3f} s   x{old / t:6.1f} vs old json")
    print(f"load average: {open('/proc/loadavg').read().split()[:3]}")


if __name__ == "__main__":
    main()
