#!/usr/bin/env python3
"""The OpenCV baseline for bench/calibrate.sh: findChessboardCorners + cornerSubPix +
calibrateCamera (k1 k2 p1 p2, k3 fixed, as ravs's default) and calibrateHandEye with each
method, on the same images; prints JSON."""
import argparse, glob, json, os, statistics, time
import cv2
import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("--images", required=True)
ap.add_argument("--board", default="9x6")
ap.add_argument("--square", type=float, default=0.025)
ap.add_argument("--poses")
ap.add_argument("--cache", help="JSON file of the corners found per image, read and extended (a rerun on some of the views detects nothing again)")
a = ap.parse_args()
cache = json.load(open(a.cache)) if a.cache and os.path.exists(a.cache) else {}
cols, rows = (int(v) for v in a.board.split("x"))
objp = np.zeros((rows * cols, 3), np.float32)
objp[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * a.square
files = sorted(f for f in glob.glob(os.path.join(a.images, "*")) if f.lower().endswith((".png", ".jpg", ".jpeg")))
obj, img, used, detect_ms = [], [], [], []
size = None
for f in files:
    g = cv2.imread(f, cv2.IMREAD_GRAYSCALE)
    size = (g.shape[1], g.shape[0])
    name = os.path.basename(f)
    if name in cache:
        found, ms = cache[name]
        ok, corners = found is not None, (np.array(found, np.float32).reshape(-1, 1, 2) if found is not None else None)
    else:
        t = time.perf_counter()
        ok, corners = cv2.findChessboardCorners(g, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            corners = cv2.cornerSubPix(g, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
        ms = (time.perf_counter() - t) * 1e3
        cache[name] = [corners.reshape(-1, 2).tolist() if ok else None, ms]
    detect_ms.append(ms)
    if ok:
        obj.append(objp)
        img.append(corners)
        used.append(os.path.basename(f))
if a.cache:
    json.dump(cache, open(a.cache, "w"))
t = time.perf_counter()
rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None, flags=cv2.CALIB_FIX_K3)
calibrate_ms = (time.perf_counter() - t) * 1e3
out = {"views": len(used), "skipped": len(files) - len(used), "used": used, "fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2],
       "k1": dist[0, 0], "k2": dist[0, 1], "p1": dist[0, 2], "p2": dist[0, 3], "rms_px": rms,
       "detect_ms_median": statistics.median(detect_ms), "calibrate_ms": calibrate_ms, "hand_eye": {}}
if a.poses:
    poses = {}
    for line in open(a.poses).read().splitlines()[1:]:
        f = line.split(",")
        poses[f[0]] = [float(v) for v in f[1:]]
    Rg, tg, Rt, tt = [], [], [], []
    for name, rv, tv in zip(used, rvecs, tvecs):
        p = poses[name]
        Rg.append(cv2.Rodrigues(np.radians(np.array(p[3:6])))[0])
        tg.append(np.array(p[0:3]).reshape(3, 1))
        Rt.append(cv2.Rodrigues(rv)[0])
        tt.append(tv)
    for name, method in [("Tsai-Lenz", cv2.CALIB_HAND_EYE_TSAI), ("Park-Martin", cv2.CALIB_HAND_EYE_PARK), ("Daniilidis", cv2.CALIB_HAND_EYE_DANIILIDIS)]:
        R, t = cv2.calibrateHandEye(Rg, tg, Rt, tt, method=method)
        rv = cv2.Rodrigues(R)[0].ravel()
        out["hand_eye"][name] = {"translation_m": t.ravel().tolist(), "theta_u_deg": np.degrees(rv).tolist()}
print(json.dumps(out, default=float))
