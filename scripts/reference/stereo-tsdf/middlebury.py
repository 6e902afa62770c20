#!/usr/bin/env python3
"""Middlebury 2014 "motorcycle" (as shipped by scikit-image): our ELAS `disparity` example vs
OpenCV StereoSGBM (MODE_SGBM_3WAY, block 5), in one run.

Reports, over non-occluded ground-truth pixels, bad-2.0 and bad-1.0 both over the pixels each
method estimates and with missing estimates counted as bad, the density, and the median time.
Middlebury's occlusion mask does not ship: it is derived by warping the left ground truth into
the right view with a z-buffer (a left pixel is visible when its disparity is the largest one
landing on its right pixel, within 1 px).

    python scripts/reference/stereo-tsdf/middlebury.py [--threads 2] [--max-disp 64]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
from skimage import data

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def read_pfm(path):
    with open(path, "rb") as f:
        magic = f.readline().strip()
        assert magic == b"Pf", magic
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        arr = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4", count=w * h)
    return np.flipud(arr.reshape(h, w)).copy()


def nonoccluded(gt):
    h, w = gt.shape
    valid = np.isfinite(gt)
    zbuf = np.full((h, w), -np.inf, dtype=np.float64)
    vs, us = np.nonzero(valid)
    d = gt[vs, us].astype(np.float64)
    ur = np.round(us - d).astype(int)
    inside = (ur >= 0) & (ur < w)
    np.maximum.at(zbuf, (vs[inside], ur[inside]), d[inside])
    mask = np.zeros((h, w), dtype=bool)
    ok = np.zeros_like(d, dtype=bool)
    ok[inside] = np.abs(d[inside] - zbuf[vs[inside], ur[inside]]) < 1.0
    mask[vs, us] = ok
    return mask


def score(est, gt, mask):
    valid = np.isfinite(est) & (est >= 0) & mask
    n_mask = mask.sum()
    err = np.abs(np.where(valid, est, 0) - np.where(mask, gt, 0))
    out = {"density": valid.sum() / n_mask}
    for t in (2.0, 1.0):
        bad = (err > t) & valid
        out[f"bad{t}_est"] = bad.sum() / max(valid.sum(), 1)
        out[f"bad{t}_all"] = (bad.sum() + (mask & ~valid).sum()) / n_mask
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--max-disp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    left, right, gt = data.stereo_motorcycle()
    gl = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    gr = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    mask = nonoccluded(gt)
    print(f"motorcycle {gl.shape[1]}x{gl.shape[0]}, GT disparity {np.nanmin(gt[np.isfinite(gt)]):.1f}.."
          f"{np.nanmax(gt[np.isfinite(gt)]):.1f}, non-occluded GT pixels {mask.sum()} "
          f"({mask.sum() / np.isfinite(gt).sum():.3f} of GT)")

    # ours
    with tempfile.TemporaryDirectory() as tmp:
        lp, rp, op = (os.path.join(tmp, n) for n in ("l.png", "r.png", "d.pfm"))
        cv2.imwrite(lp, gl)
        cv2.imwrite(rp, gr)
        env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads))
        cmd = ["cargo", "run", "--release", "--quiet", "-p", "stereo-tsdf", "--example", "disparity", "--",
               "--left", lp, "--right", rp, "--max-disp", str(a.max_disp), "--out", op,
               "--repeat", str(a.repeat)]
        res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"disparity example failed: {res.stderr.strip()}")
        print("ours:", res.stdout.strip())
        ours_ms = float(re.search(r"median ([0-9.]+) ms", res.stdout).group(1))
        ours = read_pfm(op)

    # OpenCV StereoSGBM 3-way
    cv2.setNumThreads(a.threads)
    bs = 5
    nd = ((a.max_disp + 15) // 16) * 16
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=bs,
                                 P1=8 * bs * bs, P2=32 * bs * bs, disp12MaxDiff=1,
                                 uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    times = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        raw = sgbm.compute(gl, gr)
        times.append((time.perf_counter() - t) * 1e3)
    cv_ms = float(np.median(times))
    cvd = raw.astype(np.float32) / 16.0
    cvd[raw < 0] = np.inf

    rows = [("ours (ELAS)", score(ours, gt, mask), ours_ms), ("OpenCV SGBM 3-way", score(cvd, gt, mask), cv_ms)]
    print(f"\n{a.threads} threads, disparity range 0..{a.max_disp}, non-occluded GT pixels")
    print("| method | bad-2.0 (estimated) | bad-2.0 (missing = bad) | bad-1.0 (estimated) | "
          "bad-1.0 (missing = bad) | density | median time |")
    print("|---|---|---|---|---|---|---|")
    for name, s, ms in rows:
        print(f"| {name} | {100 * s['bad2.0_est']:.2f} % | {100 * s['bad2.0_all']:.2f} % | "
              f"{100 * s['bad1.0_est']:.2f} % | {100 * s['bad1.0_all']:.2f} % | {s['density']:.3f} | {ms:.1f} ms |")
    print(f"time ratio ours / OpenCV: {ours_ms / cv_ms:.2f}")


if __name__ == "__main__":
    main()
