#!/usr/bin/env python3
"""OpenCV baseline for `bench/vision.sh`: GaussianBlur + Canny (L2) at its usual thresholds
(50, 150), the same plus cornerHarris, and, where `--match` gives ravs's edge-pixel count for
a size, Canny at the thresholds (50 s, 150 s) that give that count; on the same image resized
to each size, median of N runs. Prints JSON."""
import argparse
import json
import statistics
import time

import cv2

from cvargs import read_image, size


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--size", type=size, action="append", required=True, help="WxH")
    ap.add_argument("--threads", type=int, required=True)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--sigma", type=float, required=True, help="Gaussian σ, ravs's")
    ap.add_argument("--match", type=int, action="append", help="ravs's edge pixels at each --size, in order")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    src = read_image(args.image, cv2.IMREAD_GRAYSCALE)
    out = []
    for i, (w, h) in enumerate(args.size):
        img = cv2.resize(src, (w, h), interpolation=cv2.INTER_LINEAR)
        blurred = cv2.GaussianBlur(img, (0, 0), args.sigma)

        def edges(scale):
            return int(cv2.countNonZero(cv2.Canny(blurred, 50 * scale, 150 * scale, L2gradient=True)))

        def canny(scale=1.0):
            b = cv2.GaussianBlur(img, (0, 0), args.sigma)
            return b, cv2.Canny(b, 50 * scale, 150 * scale, L2gradient=True)

        def canny_harris():
            b, e = canny()
            return e, cv2.cornerHarris(b, 3, 3, 0.04)

        # The forms OpenCV dispatches to ("?" marks those OPENCV_CPU_DISABLE turned off).
        res = {"size": f"{w}x{h}", "threads": args.threads, "edge_pixels": edges(1.0), "cpu": cv2.getCPUFeaturesLine()}
        runs = [("canny", canny), ("canny_harris", canny_harris)]
        if args.match:
            # Bisection on the scale of both thresholds (more edges at a lower scale).
            target, lo, hi = args.match[i], 1e-3, 20.0
            for _ in range(40):
                mid = (lo * hi) ** 0.5
                if edges(mid) > target:
                    lo = mid
                else:
                    hi = mid
            scale = hi
            res["matched"] = {"target": target, "edge_pixels": edges(scale), "low": 50 * scale, "high": 150 * scale}
            runs.append(("canny_matched", lambda: canny(scale)))
        for name, fn in runs:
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
