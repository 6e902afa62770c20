#!/usr/bin/env python3
"""Side-by-side TSDF fusion on the same synthetic 640x480 depth frames: ours
(`tsdf_frames bench`) vs Open3D's CPU tensor VoxelBlockGrid (1 cm voxels, 4 cm truncation), in
one run. Reports per-frame integration time, ray-cast time (640x480 and 320x240), the ray-cast
height bias/RMS and the fused-surface height RMS over the area ahead (x 0.9..1.9 m, |y| <= 0.4 m)
against the analytic terrain (stereo_tsdf::synthetic::Terrain::rough, replicated below).

    python scripts/reference/stereo-tsdf/open3d_tsdf.py [--frames 10] [--threads 2]

Open3D's ray cast sometimes hangs inside TBB, so the Open3D part runs in a subprocess with a
timeout.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
W, H, FX, CX, CY = 640, 480, 525.0, 319.5, 239.5


def terrain_height(x, y):
    """Terrain::rough(): a 5 cm smoothed step at x = 1.3 m and four Gaussian stones."""
    t = np.clip((x - 1.3) / 0.004 + 0.5, 0.0, 1.0)
    z = 0.05 * t * t * (3.0 - 2.0 * t)
    for cx, cy, r, h in [(0.9, 0.25, 0.06, 0.04), (1.1, -0.3, 0.08, 0.05), (1.6, 0.1, 0.07, 0.04),
                         (0.7, -0.05, 0.05, 0.03)]:
        z = z + h * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))
    return z


def read_pfm(path):
    with open(path, "rb") as f:
        assert f.readline().strip() == b"Pf"
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        arr = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4", count=w * h)
    return np.flipud(arr.reshape(h, w)).copy()


def ahead(p):
    return (p[:, 0] >= 0.9) & (p[:, 0] <= 1.9) & (np.abs(p[:, 1]) <= 0.4)


def open3d_part(frames_dir, threads, out_json):
    os.environ["OMP_NUM_THREADS"] = str(threads)
    import open3d as o3d
    import open3d.core as o3c
    dev = o3c.Device("CPU:0")
    poses = np.loadtxt(os.path.join(frames_dir, "poses.txt")).reshape(-1, 3, 4)
    n = len(poses)
    intr = o3c.Tensor([[FX, 0, CX], [0, FX, CY], [0, 0, 1]], o3c.float64)
    vbg = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
                                        attr_channels=((1), (1)), voxel_size=0.01, block_resolution=8,
                                        block_count=50000, device=dev)
    t_int = []
    for k in range(n):
        d = read_pfm(os.path.join(frames_dir, f"depth_{k:03d}.pfm"))
        depth = o3d.t.geometry.Image(o3c.Tensor(d.astype(np.float32)))
        T = np.eye(4)
        T[:3, :] = poses[k]
        extr = o3c.Tensor(np.linalg.inv(T), o3c.float64)
        t = time.perf_counter()
        coords = vbg.compute_unique_block_coordinates(depth, intr, extr, depth_scale=1.0, depth_max=5.0,
                                                      trunc_voxel_multiplier=4.0)
        vbg.integrate(coords, depth, intr, extr, depth_scale=1.0, depth_max=5.0, trunc_voxel_multiplier=4.0)
        t_int.append((time.perf_counter() - t) * 1e3)
    res = {"integrate_ms": float(np.median(t_int)), "frames": n}
    T = np.eye(4)
    T[:3, :] = poses[-1]
    extr = o3c.Tensor(np.linalg.inv(T), o3c.float64)
    d = read_pfm(os.path.join(frames_dir, f"depth_{n - 1:03d}.pfm"))
    coords = vbg.compute_unique_block_coordinates(o3d.t.geometry.Image(o3c.Tensor(d)), intr, extr, 1.0, 5.0, 4.0)
    for scale, key in ((1, "raycast640_ms"), (2, "raycast320_ms")):
        K = o3c.Tensor([[FX / scale, 0, (CX + 0.5) / scale - 0.5], [0, FX / scale, (CY + 0.5) / scale - 0.5],
                        [0, 0, 1]], o3c.float64)
        ts = []
        for _ in range(5):
            t = time.perf_counter()
            r = vbg.ray_cast(coords, K, extr, W // scale, H // scale, render_attributes=["depth", "normal"],
                             depth_scale=1.0, depth_min=0.2, depth_max=5.0, weight_threshold=1.0,
                             trunc_voxel_multiplier=4.0)
            ts.append((time.perf_counter() - t) * 1e3)
        res[key] = float(np.median(ts))
        if scale == 1:
            z = r["depth"].numpy()[..., 0]
            v, u = np.nonzero(z > 0)
            zz = z[v, u]
            pc = np.stack([(u - CX) / FX * zz, (v - CY) / FX * zz, zz], axis=1)
            pw = pc @ T[:3, :3].T + T[:3, 3]
            pw = pw[ahead(pw)]
            e = pw[:, 2] - terrain_height(pw[:, 0], pw[:, 1])
            res["raycast_bias_mm"] = float(1e3 * e.mean())
            res["raycast_rms_mm"] = float(1e3 * np.sqrt((e ** 2).mean()))
    mesh = vbg.extract_triangle_mesh(weight_threshold=1.0)
    p = mesh.vertex.positions.numpy().astype(np.float64)
    p = p[ahead(p)]
    e = p[:, 2] - terrain_height(p[:, 0], p[:, 1])
    res["mesh_bias_mm"] = float(1e3 * e.mean())
    res["mesh_rms_mm"] = float(1e3 * np.sqrt((e ** 2).mean()))
    res["mesh_vertices_ahead"] = int(len(p))
    with open(out_json, "w") as f:
        json.dump(res, f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--open3d-only", nargs=2, metavar=("DIR", "JSON"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.open3d_only:
        open3d_part(a.open3d_only[0], a.threads, a.open3d_only[1])
        return
    env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads))
    cargo = ["cargo", "run", "--release", "--quiet", "-p", "stereo-tsdf", "--example", "tsdf_frames", "--"]
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(cargo + ["render", "--out", tmp, "--frames", str(a.frames)], cwd=ROOT, env=env, check=True,
                       stdout=subprocess.DEVNULL)
        ours_txt = subprocess.run(cargo + ["bench", "--dir", tmp], cwd=ROOT, env=env, check=True,
                                  capture_output=True, text=True).stdout
        ours = {k: float(v) for k, v in re.findall(r"(\w+) ([-0-9.]+)", ours_txt)}
        out_json = os.path.join(tmp, "o3d.json")
        try:
            subprocess.run([sys.executable, __file__, "--threads", str(a.threads), "--open3d-only", tmp, out_json],
                           timeout=600, check=True)
            o3d = json.load(open(out_json))
        except subprocess.TimeoutExpired:
            sys.exit("Open3D timed out (its TBB ray cast hangs sometimes); rerun")
    print(f"{a.frames} frames 640x480, 1 cm voxels, 4 cm truncation, {a.threads} threads")
    print("| quantity | ours | Open3D VoxelBlockGrid | ratio ours/Open3D |")
    print("|---|---|---|---|")
    for key, label in [("integrate_ms", "integration per frame (ms)"), ("raycast640_ms", "ray cast 640x480 (ms)"),
                       ("raycast320_ms", "ray cast 320x240 (ms)")]:
        print(f"| {label} | {ours[key]:.2f} | {o3d[key]:.2f} | {ours[key] / o3d[key]:.2f} |")
    print(f"| ray-cast height bias (mm) | {ours['raycast_bias_mm']:.2f} | {o3d['raycast_bias_mm']:.2f} | |")
    print(f"| ray-cast height RMS (mm) | {ours['raycast_rms_mm']:.2f} | {o3d['raycast_rms_mm']:.2f} | |")
    print(f"| fused height RMS (mm; ours: height_at on a 1 cm grid, Open3D: mesh vertices) | "
          f"{ours['height_rms_mm']:.2f} | {o3d['mesh_rms_mm']:.2f} | {ours['height_rms_mm'] / o3d['mesh_rms_mm']:.2f} |")
    print(f"| fused height bias (mm) | {ours['height_bias_mm']:.2f} | {o3d['mesh_bias_mm']:.2f} | |")


if __name__ == "__main__":
    main()
