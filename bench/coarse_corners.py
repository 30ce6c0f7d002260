#!/usr/bin/env python3
"""A probe, not a detector: how many of the full-resolution Harris corners a search at half
resolution would find, and how many 64-pixel tiles it would leave to compute at full
resolution. It prices a coarse-to-fine corner search for `bench/RESULTS.md` before anyone builds
one. OpenCV stands in for ravs's stages (blur, Sobel, the Gaussian window), so the corners are
close to ravs's, not the same bits. Run with the benchmark's OpenCV (bench/opencv-venv.sh):
target/bench-venv/bin/python bench/coarse_corners.py --image IMAGE [--size 4096x2160]."""
import cv2
import numpy as np

from cvargs import corner_probe_args, read_image

K = 0.04


def window(products, sigma):
    """The tensor's products (xx, xy, yy) under a Gaussian window of radius ceil(3σ)."""
    side = 2 * int(np.ceil(3 * sigma)) + 1
    return tuple(cv2.GaussianBlur(p, (side, side), sigma) for p in products)


def response(a, b, c):
    """Harris's response of the averaged tensor (a, b; b, c)."""
    return a * c - b * b - K * (a + c) ** 2


def harris(xx, xy, yy, sigma):
    """The response of the tensor (xx, xy; xy, yy) under a Gaussian window of radius ceil(3σ)."""
    return response(*window((xx, xy, yy), sigma))


def peaks(resp, radius, quality, n):
    """The n strongest maxima of their (2 radius + 1)² window above quality x the strongest."""
    top = cv2.dilate(resp, np.ones((2 * radius + 1, 2 * radius + 1), np.uint8))
    ys, xs = np.nonzero((resp >= top) & (resp > quality * resp.max()))
    order = np.argsort(-resp[ys, xs])[:n]
    return xs[order], ys[order]


def gradients(src, w, h):
    """ravs's front, stood in for by OpenCV: the grey image resized to w x h, blurred at σ 3,
    and its Sobel derivatives (gx, gy)."""
    grey = cv2.resize(src, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    smooth = cv2.GaussianBlur(grey, (0, 0), 3)
    return cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)


def main():
    args = corner_probe_args("WxH, both even")
    src = read_image(args.image, cv2.IMREAD_GRAYSCALE)
    w, h = args.size
    if w % 2 or h % 2:
        raise SystemExit(f"--size {w}x{h}: both sides must be even")
    # ravs's defaults: blur σ 3, Sobel, window σ 1, suppression radius 3, quality 0.01.
    gx, gy = gradients(src, w, h)
    products = (gx * gx, gx * gy, gy * gy)
    fx, fy = peaks(harris(*products, 1.0), 3, 0.01, args.corners)
    print(f"{args.image} at {w}x{h}: {len(fx)} full-resolution corners")
    # Half resolution: the tensor averaged over 2x2 pixels, the window and radius halved.
    pooled = [p.reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3)) for p in products]
    tiles_all = -(-w // 64) * -(-h // 64)
    for sigma in (0.5, 0.75):
        coarse = harris(*pooled, sigma)
        for n in (args.corners, 2 * args.corners, 4 * args.corners):
            cx, cy = peaks(coarse, 2, 0.01, n)
            dist = np.hypot(fx[:, None] - (2 * cx + 0.5), fy[:, None] - (2 * cy + 0.5)).min(axis=1)
            tiles = len(set(zip(2 * cx // 64, 2 * cy // 64)))
            print(
                f"window σ {sigma} at half resolution, {n} candidates: "
                f"{np.mean(dist <= 2):.1%} of the corners within 2 px, {np.mean(dist <= 3):.1%} within 3 px; "
                f"{tiles} of {tiles_all} 64-pixel tiles hold a candidate"
            )


if __name__ == "__main__":
    main()
