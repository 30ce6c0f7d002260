#!/usr/bin/env python3
"""Mirror-tiles an image at its own scale to WxH (no seams: each tile is the mirror of its
neighbour), for `bench/vision-native.sh`: a frame with a photograph's detail per pixel, where
resizing a BSDS image up to 4096x2160 smooths it 8.5 times over."""
import argparse

import cv2
import numpy as np

from cvargs import read_image, size


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--size", type=size, required=True, help="WxH")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    src = read_image(args.image, cv2.IMREAD_COLOR)
    w, h = args.size
    row = np.concatenate([src, src[:, ::-1]], axis=1)
    block = np.concatenate([row, row[::-1]], axis=0)
    tiled = np.tile(block, (h // block.shape[0] + 1, w // block.shape[1] + 1, 1))[:h, :w]
    if not cv2.imwrite(args.out, tiled):
        raise SystemExit(f"{args.out}: cannot write image")


if __name__ == "__main__":
    main()
