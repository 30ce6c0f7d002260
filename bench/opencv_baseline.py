#!/usr/bin/env python3
"""OpenCV baseline for `bench/vision.sh`: GaussianBlur + Canny (L2), and the same plus
cornerHarris, on the same image resized to each size, median of N runs. Prints JSON."""
import argparse
import json
import statistics
import time

import cv2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--size", action="append", required=True, help="WxH")
    ap.add_argument("--threads", type=int, required=True)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--sigma", type=float, required=True, help="Gaussian σ, ravs's")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    src = cv2.imread(args.image, cv2.IMREAD_GRAYSCALE)
    if src is None:
        raise SystemExit(f"{args.image}: cannot read image")
    out = []
    for size in args.size:
        w, h = (int(v) for v in size.lower().split("x"))
        img = cv2.resize(src, (w, h), interpolation=cv2.INTER_LINEAR)

        def canny():
            b = cv2.GaussianBlur(img, (0, 0), args.sigma)
            return b, cv2.Canny(b, 50, 150, L2gradient=True)

        def canny_harris():
            b, e = canny()
            return e, cv2.cornerHarris(b, 3, 3, 0.04)

        res = {"size": size, "threads": args.threads}
        for name, fn in (("canny", canny), ("canny_harris", canny_harris)):
            for _ in range(3):
                fn()
            times = []
            for _ in range(args.frames):
                t = time.perf_counter()
                fn()
                times.append((time.perf_counter() - t) * 1e3)
            res[name] = {"median_ms": statistics.median(times)}
        out.append(res)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
