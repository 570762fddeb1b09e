#!/usr/bin/env python3
"""Generate rdhslam's 256 steered-BRIEF test pairs (cpp/src/orb/brief_pattern.cc).

BRIEF paper (Calonder et al. 2010), sampling strategy G II: both points of a test are drawn
i.i.d. from an isotropic Gaussian with sigma^2 = S^2 / 25 around the patch centre, S = 31.
Coordinates are rounded to integers; a point outside the disc of radius 15 is redrawn (so every
rotated point stays inside the orientation patch), and a pair whose points coincide or that
repeats an earlier pair is redrawn. Random numbers: SplitMix64 with a fixed seed, Box-Muller.

Run: scripts/gen_brief_pattern.py > table.txt (the numbers pasted into brief_pattern.cc).
"""
import math

SEED = 0x5244485F4F524231  # "RDH_ORB1"
MASK = (1 << 64) - 1
state = SEED


def next_u64():
    global state
    state = (state + 0x9E3779B97F4A7C15) & MASK
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def uniform():
    return ((next_u64() >> 11) + 0.5) / float(1 << 53)


def gaussian_pair(sigma):
    r = math.sqrt(-2.0 * math.log(uniform()))
    a = 2.0 * math.pi * uniform()
    return sigma * r * math.cos(a), sigma * r * math.sin(a)


def point(sigma=31.0 / 5.0, radius=15):
    while True:
        x, y = gaussian_pair(sigma)
        x, y = int(round(x)), int(round(y))
        if x * x + y * y <= radius * radius:
            return x, y


pairs = []
seen = set()
while len(pairs) < 256:
    p, q = point(), point()
    if p == q or (p, q) in seen:
        continue
    seen.add((p, q))
    pairs.append((p[0], p[1], q[0], q[1]))

for i in range(0, 256, 4):
    print("    " + " ".join("{%d, %d, %d, %d}," % t for t in pairs[i:i + 4]))
