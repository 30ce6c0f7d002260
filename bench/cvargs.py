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
