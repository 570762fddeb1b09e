#!/usr/bin/env python3
"""Copy a sequence folder with depth-camera edge shadows carved into its depth images.

Real time-of-flight and structured-light depth cameras (Kinect V2, Kinect v1, RealSense) leave
a band without depth beside the near side of depth edges; the synthetic renderer drops only
isolated edge pixels. This writes SEQ's copy to OUT with, in every depth PNG, BAND pixels
zeroed on the far side of each horizontal depth jump larger than JUMP metres, so the effect of
such holes on registration and tracking can be measured on sequences with ground truth.

    scripts/depth_shadows.py SEQ OUT [--band 4] [--jump 0.15]

Everything but depth/ is linked (symlinks), so OUT costs only the new depth images. Needs
numpy and Pillow (Debian: python3-numpy python3-pil).
"""
import argparse
import os
import sys

import numpy as np
from PIL import Image


def depth_factor(seq):
    """The calibration's depth_factor (file units per metre), 1000 when not found."""
    path = os.path.join(seq, "calibration.yaml")
    try:
        with open(path) as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "depth_factor":
                    return float(value)
    except OSError:
        pass
    return 1000.0


def carve(depth, jump_units, band):
    d = depth.astype(np.int64)
    a, b = d[:, :-1], d[:, 1:]
    both = (a > 0) & (b > 0)
    far_right = both & (b - a > jump_units)
    far_left = both & (a - b > jump_units)
    out = depth.copy()
    h, w = depth.shape
    for k in range(band):
        # Far side to the right of column x: columns x+1 .. x+band.
        ys, xs = np.nonzero(far_right)
        xs = xs + 1 + k
        keep = xs < w
        out[ys[keep], xs[keep]] = 0
        # Far side to the left: columns x-band+1 .. x.
        ys, xs = np.nonzero(far_left)
        xs = xs - k
        keep = xs >= 0
        out[ys[keep], xs[keep]] = 0
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("seq", help="sequence folder (depth/ of 16-bit PNGs)")
    p.add_argument("out", help="output folder (must not exist)")
    p.add_argument("--band", type=int, default=4, help="shadow width, pixels (default 4)")
    p.add_argument("--jump", type=float, default=0.15, help="depth jump, metres (default 0.15)")
    args = p.parse_args()
    if os.path.exists(args.out):
        sys.exit(f"{args.out} exists")
    depth_dir = os.path.join(args.seq, "depth")
    if not os.path.isdir(depth_dir):
        sys.exit(f"{depth_dir}: no depth folder")
    os.makedirs(os.path.join(args.out, "depth"))
    for name in os.listdir(args.seq):
        if name != "depth":
            os.symlink(os.path.abspath(os.path.join(args.seq, name)), os.path.join(args.out, name))
    jump_units = args.jump * depth_factor(args.seq)
    zeroed = total = 0
    for name in sorted(os.listdir(depth_dir)):
        src = os.path.join(depth_dir, name)
        img = np.array(Image.open(src))
        if img.dtype != np.uint16:
            sys.exit(f"{src}: not a 16-bit depth image")
        out = carve(img, jump_units, args.band)
        zeroed += int(np.count_nonzero((img > 0) & (out == 0)))
        total += img.size
        Image.fromarray(out).save(os.path.join(args.out, "depth", name))
    print(f"{args.out}: {100.0 * zeroed / max(total, 1):.2f} % of the depth pixels carved")


if __name__ == "__main__":
    main()
