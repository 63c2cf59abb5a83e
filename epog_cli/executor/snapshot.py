"""A top-down picture of the world (TinyRenderer, no GUI needed), written as a PNG.

Pixels are coloured by what the segmentation mask says is there — furniture brown, objects blue,
injected obstacles red, parking mats yellow, the robot green, floor grey — and shaded by the
renderer's image; the walked path is drawn in black.
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pybullet as p

from epog_cli.atomic import write_bytes_atomic
from epog_cli.vocabulary import PARKING_CATEGORY

COLOURS = {"receptacle": (150, 110, 70), "object": (60, 110, 200), "obstacle": (210, 50, 40),
           "parking": (230, 200, 60), "robot": (40, 160, 70), "floor": (205, 205, 205)}


def encode_png(rgb: np.ndarray) -> bytes:
    """Return the PNG bytes of an (h, w, 3) uint8 image."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def _palette(world) -> dict[int, tuple[int, int, int]]:
    out = {world.floor: COLOURS["floor"], world.robot: COLOURS["robot"]}
    for nid, b in world.bodies.items():
        n = world.scene.node(nid)
        key = ("parking" if n.category == PARKING_CATEGORY else "obstacle" if "|inj|" in nid else n.kind)
        out[b] = COLOURS.get(key, COLOURS["object"])
    for b in world.lids.values():
        out[b] = COLOURS["receptacle"]
    return out


def render(world, width: int = 480, height: int = 480) -> np.ndarray:
    """Return an (height, width, 3) uint8 top-down image of ``world``."""
    pts = [q for r in world.scene.rooms() if r.polygon for q in r.polygon]
    xs, ys = [q[0] for q in pts], [q[1] for q in pts]
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0) * 1.05
    fov = 30.0
    dist = span / 2 / math.tan(math.radians(fov / 2)) + 2.0
    view = p.computeViewMatrix((cx, cy, dist), (cx, cy, 0), (0, 1, 0))
    proj = p.computeProjectionMatrixFOV(fov, width / height, 0.5, dist + 5)
    _, _, rgba, _, seg = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                          physicsClientId=world.cid)
    shade = np.reshape(np.asarray(rgba, dtype=np.float32), (height, width, 4))[:, :, :3].mean(axis=2) / 255.0
    seg = np.reshape(np.asarray(seg), (height, width))
    body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    img = np.full((height, width, 3), 255, dtype=np.float32)
    for b, col in _palette(world).items():
        img[body == b] = col
    img *= (0.55 + 0.45 * shade)[:, :, None]
    out = np.clip(img, 0, 255).astype(np.uint8)
    scale = height / 2 / (math.tan(math.radians(fov / 2)) * dist)  # pixels per metre at z = 0
    for (x0, y0), (x1, y1) in zip(world.path, world.path[1:]):
        for t in np.linspace(0.0, 1.0, 20):
            px = int(width / 2 + ((x0 + (x1 - x0) * t) - cx) * scale)
            py = int(height / 2 - ((y0 + (y1 - y0) * t) - cy) * scale)
            out[max(py - 1, 0):py + 2, max(px - 1, 0):px + 2] = 0
    return out


def render_png(world, path, width: int = 480, height: int = 480) -> None:
    """Write :func:`render`'s image to ``path`` as a PNG (atomically)."""
    write_bytes_atomic(path, encode_png(render(world, width, height)))
