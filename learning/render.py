"""RGB rendering of a GUARDIAN world (PNG frames, animated GIFs).

Cells are shaded by value (dark = low, light = high, black = destroyed), civilian areas are
tinted green, BLUE drones are blue squares, RED drones red squares, CCTVs yellow diamonds
with their view range outlined, and the last step's shots are lines (white = hit, grey =
miss).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .world import BLUE, World


def render_world(world: World, size: int = 512) -> np.ndarray:
    m, n = world.config.grid
    px = max(2, size // max(m, n))
    vmax = world.config.v_max or 1.0
    v = np.clip(world.values / vmax, 0.0, 1.0)
    base = (40 + 170 * v).astype(np.uint8)
    rgb = np.stack([base, base, base], -1)
    alive = world.values > 0
    civ = world.civilian & alive
    rgb[civ] = np.stack([(base[civ] * 0.55).astype(np.uint8),
                         np.minimum(255, base[civ] * 0.9 + 60).astype(np.uint8),
                         (base[civ] * 0.55).astype(np.uint8)], -1)
    rgb[~alive] = (0, 0, 0)
    img = Image.fromarray(np.repeat(np.repeat(rgb, px, 0), px, 1), "RGB")
    draw = ImageDraw.Draw(img)

    def centre(pos: tuple[int, int]) -> tuple[float, float]:
        return (pos[1] * px + px / 2, pos[0] * px + px / 2)

    for c in world.cctvs:
        cx, cy = centre(c.pos)
        r = px * 0.45
        colour = (255, 215, 0) if c.alive else (110, 90, 0)
        draw.polygon([(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)], fill=colour)
        if c.alive:
            vr = (c.view_range + 0.5) * px
            draw.rectangle([cx - vr, cy - vr, cx + vr, cy + vr], outline=(120, 100, 20))
    for d in world.drones:
        if not d.alive:
            continue
        x0, y0 = d.pos[1] * px, d.pos[0] * px
        colour = (40, 110, 255) if d.team == BLUE else (235, 40, 40)
        inset = max(0, px // 6)
        draw.rectangle([x0 + inset, y0 + inset, x0 + px - 1 - inset, y0 + px - 1 - inset],
                       fill=colour)
    for _shooter, src, dst, ok in world.last_events.shots:
        a, b = centre(src), centre(dst)
        if src == dst:
            draw.ellipse([a[0] - px, a[1] - px, a[0] + px, a[1] + px],
                         outline=(255, 140, 0), width=max(1, px // 4))
        else:
            draw.line([a, b], fill=(255, 255, 255) if ok else (150, 150, 150),
                      width=max(1, px // 4))
    return np.asarray(img, dtype=np.uint8)


def save_frames(frames: Sequence[np.ndarray], path: str | Path, fps: int = 5) -> Path:
    """Write one frame as PNG or several as an animated GIF (by the file suffix)."""
    path = Path(path)
    if not frames:
        raise ValueError("no frames to save")
    suffix = path.suffix.lower()
    if suffix == ".png":
        Image.fromarray(frames[-1]).save(path)
    elif suffix == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:],
                       duration=int(1000 / max(fps, 1)), loop=0)
    else:
        raise ValueError(f"--out must end in .png or .gif, got {path.name!r}")
    return path
