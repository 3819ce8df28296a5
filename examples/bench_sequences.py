"""Benchmark: scenes from recorded sequences (streamed), and normals on duplicated points.

Part 1 writes a synthetic recording (binary PLY files without normals, point counts
varying by +-5 % around N, as a stereo reconstruction gives) and builds the scene file
from it with ``coverage-opt``'s streaming writer, in a child process whose peak
resident memory is measured (``ru_maxrss``). It does so for two sequence lengths, so
that the peak can be seen not to grow with the number of frames, and prints the time a
frame and the extrapolation to the full size.

Part 2 times the normal estimate on identical and on duplicated points against the
previous implementation (a k-d tree on the raw points, which cannot split identical
points and becomes quadratic).

    .venv/bin/python examples/bench_sequences.py                    # 100k points, 10 and 40 frames
    .venv/bin/python examples/bench_sequences.py --frames 20,100 --points 100000
    .venv/bin/python examples/bench_sequences.py --skip-stream      # part 2 only
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def write_recording(folder: Path, n_frames: int, n_points: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    for f in range(n_frames):
        n = int(n_points * rng.uniform(0.95, 1.05))
        xy = rng.uniform(-150, 150, (n, 2))
        z = 20 + 60 * np.exp(-(xy ** 2).sum(axis=1) / 5000.0) + 3 * np.sin(f / 10)
        pts = np.column_stack([xy, z]).astype("<f4")
        head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n"
                "property float x\nproperty float y\nproperty float z\nend_header\n")
        (folder / f"frame_{f:05d}.ply").write_bytes(head.encode() + pts.tobytes())


def _build(folder, out, n_points, queue):
    from problems.sequences import scene_from_clouds

    times = []
    last = [time.perf_counter()]

    def progress(done, total):
        now = time.perf_counter()
        times.append(now - last[0])
        last[0] = now

    t0 = time.perf_counter()
    scene_from_clouds(folder, units="mm", points=n_points, output=out, progress=progress)
    total = time.perf_counter() - t0
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    queue.put((total, times, peak_kib))


def _baseline(queue):
    import problems.sequences  # noqa: F401 - the imports alone, for the baseline

    queue.put(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def stream(frames_list, n_points, full_frames, full_points):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_baseline, args=(q,))
    p.start()
    base = q.get()
    p.join()
    print(f"load average before: {open('/proc/loadavg').read().split()[:3]}")
    print(f"child process after imports: peak RSS {base / 1024:.0f} MiB")
    per_frame = []
    for n_frames in frames_list:
        d = Path(tempfile.mkdtemp(prefix="bench_seq_"))
        try:
            rec = d / "rec"
            rec.mkdir()
            write_recording(rec, n_frames, n_points)
            q = ctx.Queue()
            p = ctx.Process(target=_build, args=(rec, d / "scene.npz", n_points, q))
            p.start()
            total, times, peak = q.get()
            p.join()
            size = (d / "scene.npz").stat().st_size
            med = statistics.median(times)
            per_frame.append(med)
            print(f"{n_frames:5d} frames x {n_points} points: {total:7.1f} s, "
                  f"median {med * 1000:6.0f} ms/frame (worst {max(times) * 1000:.0f} ms), "
                  f"peak RSS {peak / 1024:6.0f} MiB, file {size / 2**20:.0f} MiB, "
                  f"load {open('/proc/loadavg').read().split()[0]}")
        finally:
            shutil.rmtree(d, ignore_errors=True)
    scale = full_points / n_points
    est = statistics.median(per_frame) * scale * full_frames
    print(f"extrapolated to {full_frames} frames x {full_points} points: about "
          f"{est / 60:.0f} min (time a frame is linear in the frame count, "
          f"O(N log N) in the points), file {full_frames * full_points * 48 / 2**30:.1f} GiB; "
          f"peak memory stays that of one frame")


def _normals_raw_tree(pts, k=16):
    """The previous implementation: the k-d tree on the raw points."""
    from scipy.spatial import cKDTree

    kk = min(k, len(pts))
    _, idx = cKDTree(pts).query(pts, k=kk)
    nb = pts[idx] - pts[idx].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.matmul(nb.transpose(0, 2, 1), nb))
    return vecs[:, :, 0]


def _time(fn, *a, repeat=3):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(*a)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def normals(old_sizes, new_sizes):
    from problems.normals import estimate_normals

    print(f"\nnormals, load average {open('/proc/loadavg').read().split()[:3]}")
    print(f"{'cloud':<28} {'N':>9} {'previous s':>11} {'now s':>8} {'ratio':>7}")
    rng = np.random.default_rng(0)
    for n in sorted(set(old_sizes) | set(new_sizes)):
        for kind in ("identical", "each point x4", "distinct"):
            if kind == "identical":
                pts = np.ones((n, 3))
            elif kind == "each point x4":
                pts = np.repeat(rng.uniform(-100, 100, (n // 4, 3)), 4, axis=0)
            else:
                pts = rng.uniform(-100, 100, (n, 3))
            new = _time(estimate_normals, pts, repeat=3 if n <= 200_000 else 1)
            if n in old_sizes:
                old = _time(_normals_raw_tree, pts, repeat=1)
                print(f"{kind:<28} {n:>9} {old:>11.2f} {new:>8.3f} {old / new:>7.0f}")
            else:
                print(f"{kind:<28} {n:>9} {'-':>11} {new:>8.3f} {'':>7}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", default="10,40", help="sequence lengths to stream")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--full-frames", type=int, default=1000)
    ap.add_argument("--full-points", type=int, default=100_000)
    ap.add_argument("--old-sizes", default="10000,20000,40000",
                    help="sizes at which the previous implementation is timed too")
    ap.add_argument("--new-sizes", default="100000,200000,1000000")
    ap.add_argument("--skip-stream", action="store_true")
    ap.add_argument("--skip-normals", action="store_true")
    a = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if not a.skip_stream:
        stream([int(x) for x in a.frames.split(",")], a.points, a.full_frames, a.full_points)
    if not a.skip_normals:
        normals([int(x) for x in a.old_sizes.split(",")],
                [int(x) for x in a.new_sizes.split(",")])


if __name__ == "__main__":
    main()
