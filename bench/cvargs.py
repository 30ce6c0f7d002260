"""The arguments the bench's OpenCV scripts share: a frame size and an image to read, each
refused with a message that names what was wrong."""
import argparse

import cv2


def size(text):
    """An argparse type: `WxH` as (W, H), both positive whole numbers."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise argparse.ArgumentTypeError(f"`{text}` is not a size (expected WxH, e.g. 4096x2160)")
    return int(parts[0]), int(parts[1])


def read_image(path, flags):
    """The image at `path` read with OpenCV's `flags`; exits naming the path where it cannot."""
    image = cv2.imread(path, flags)
    if image is None:
        raise SystemExit(f"{path}: cannot read image")
    return image


def corner_probe_args(size_help="WxH"):
    """The corner probes' arguments: --image, --size (WxH, 4096x2160 unless given) and
    --corners (ravs's max_corners, 500 unless given)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", required=True)
    ap.add_argument("--size", type=size, default="4096x2160", help=size_help)
    ap.add_argument("--corners", type=int, default=500, help="ravs's max_corners")
    return ap.parse_args()
