#!/usr/bin/env python3
"""A probe, not a detector: how much of a frame an exact pruning of the Harris pass could skip.
A tile of the response can be skipped only where a bound proves it below the cut, so this
compares the tiles (or cells) that really hold a response above the cut with those that two
cheap bounds keep, at the quality cut (1% of the strongest) and at the response of the
`--corners`-th strongest corner (the most any cut could rise to):
- the trace bound: R <= (1/4 - k) T² with T = A + C, the tensor's trace under the window, taken
  at its maximum over the tile;
- the envelope bound: R <= (1 - 4k) det(M_env), where M_env sums the tensor under the largest
  weight each pixel has from any point of the cell (M <= M_env for the whole cell).
OpenCV stands in for ravs's stages, as in `coarse_corners.py`. Run with the benchmark's OpenCV
(bench/opencv-venv.sh): target/bench-venv/bin/python bench/corner_bounds.py --image IMAGE."""
import cv2
import numpy as np

from coarse_corners import K, gradients, peaks, response, window
from cvargs import corner_probe_args, read_image

# ravs's corner window: σ 1, radius ceil(3σ).
SIGMA, RADIUS = 1.0, 3


def cell_max(values, side):
    """The maximum of `values` over each side x side cell (the frame padded to whole cells)."""
    h, w = values.shape
    padded = np.full((-(-h // side) * side, -(-w // side) * side), -np.inf, np.float32)
    padded[:h, :w] = values
    return padded.reshape(padded.shape[0] // side, side, padded.shape[1] // side, side).max(axis=(1, 3))


def envelope_det(products, side):
    """(1 - 4k) det of the tensor under each cell's envelope window, per cell."""
    w1 = cv2.getGaussianKernel(2 * RADIUS + 1, SIGMA).ravel()
    reach = side + 2 * RADIUS
    env = np.zeros(reach)
    for o in range(side):
        env[o : o + 2 * RADIUS + 1] = np.maximum(env[o : o + 2 * RADIUS + 1], w1)
    h, w = products[0].shape
    ch, cw = -(-h // side), -(-w // side)
    sums = []
    for p in products:
        padded = np.zeros((ch * side + 2 * RADIUS, cw * side + 2 * RADIUS))
        padded[RADIUS : RADIUS + h, RADIUS : RADIUS + w] = p
        rows = np.stack([env @ padded[i * side : i * side + reach] for i in range(ch)])
        sums.append(np.stack([rows[:, j * side : j * side + reach] @ env for j in range(cw)], axis=1))
    a, b, c = sums
    return (1 - 4 * K) * (a * c - b * b)


def main():
    args = corner_probe_args()
    w, h = args.size
    gx, gy = gradients(read_image(args.image, cv2.IMREAD_GRAYSCALE), w, h)
    products = (gx * gx, gx * gy, gy * gy)
    a, b, c = window(products, SIGMA)
    resp = response(a, b, c)
    fx, fy = peaks(resp, RADIUS, 0.01, args.corners)
    cuts = {"the 1% cut": 0.01 * resp.max(), f"the {len(fx)}th corner's response": resp[fy[-1], fx[-1]]}
    trace = (0.25 - K) * (a + c) ** 2
    print(f"{args.image} at {w}x{h}; share of tiles or cells each bound must compute, against those holding a response above the cut")
    for name, cut in cuts.items():
        for cell in (64, 32, 16):
            print(
                f"{name}, {cell}-pixel tiles: {np.mean(cell_max(resp, cell) >= cut):.1%} hold one; "
                f"the trace bound keeps {np.mean(cell_max(trace, cell) >= cut):.1%}"
            )
        for cell in (4, 8, 16):
            env = envelope_det(products, cell)
            tiles = cell_max(env.astype(np.float32), 64 // cell)
            print(
                f"{name}, {cell}-pixel cells: {np.mean(cell_max(resp, cell) >= cut):.1%} hold one; "
                f"the envelope bound keeps {np.mean(env >= cut):.1%} of cells, {np.mean(tiles >= cut):.1%} of 64-pixel tiles"
            )


if __name__ == "__main__":
    main()
