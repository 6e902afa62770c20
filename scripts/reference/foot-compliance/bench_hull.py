"""Side-by-side reference for foot-compliance's contact reduction benchmark.

Reduces the same 50 contact points as `benches/tick.rs` (`reduce_50_contacts`: a 10 x 5 grid,
4 mm x 6 mm spacing, from (-0.11, -0.02) in the sole frame) to their convex hull with
scipy.spatial.ConvexHull (Qhull) and prints the median time per call, plus the hull vertices
so the result can be compared with ours (the rectangle's four corners).

Usage: python bench_hull.py  (after pip install -r requirements.txt)
"""

import statistics
import time

import numpy as np
from scipy.spatial import ConvexHull


def patch():
    pts = [(-0.11 + 0.004 * i, -0.02 + 0.006 * j) for i in range(10) for j in range(5)]
    return np.array(pts)


def main():
    pts = patch()
    hull = ConvexHull(pts)
    print("hull vertices:", sorted(map(tuple, np.round(pts[hull.vertices], 6))))
    samples = []
    for _ in range(200):
        n = 200
        t0 = time.perf_counter_ns()
        for _ in range(n):
            ConvexHull(pts)
        samples.append((time.perf_counter_ns() - t0) / n)
    print(f"scipy ConvexHull, 50 points: median {statistics.median(samples) / 1000:.2f} us per call")


if __name__ == "__main__":
    main()
