"""Contact sheets: many per-episode pictures (e.g. navigation top-downs) in one labelled image."""

from __future__ import annotations

import math
from collections.abc import Sequence


def contact_sheet(paths: Sequence[str], labels: Sequence[str], out: str, cols: int = 6, tile_w: int = 320,
                  colors: Sequence[str | tuple[int, int, int]] | None = None) -> str:
    """Tile ``paths`` (any image files; missing ones become grey tiles) ``cols`` per row, each scaled to ``tile_w``
    pixels wide with its aspect kept, under a caption strip with its label (``colors``: one per tile, e.g. green
    for a success). Writes ``out`` (format from its suffix) and returns it."""
    from PIL import Image, ImageDraw

    if len(paths) != len(labels) or (colors is not None and len(colors) != len(paths)):
        raise ValueError("contact_sheet: paths, labels (and colors) must have the same length")
    if not paths:
        raise ValueError("contact_sheet: no pictures")
    if cols < 1 or tile_w < 16:
        raise ValueError(f"contact_sheet: cols must be ≥ 1 and tile_w ≥ 16, got {cols}, {tile_w}")
    tiles: list[Image.Image | None] = []
    for p in paths:
        try:
            with Image.open(p) as src:
                im = src.convert("RGB")
                h = max(1, round(im.height * tile_w / im.width))
                tiles.append(im.resize((tile_w, h)))
        except (OSError, ValueError):
            tiles.append(None)
    tile_h = max((t.height for t in tiles if t is not None), default=tile_w)
    cap = 22
    rows = math.ceil(len(tiles) / cols)
    sheet = Image.new("RGB", (cols * tile_w, rows * (tile_h + cap)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (t, label) in enumerate(zip(tiles, labels, strict=True)):
        x, y = (i % cols) * tile_w, (i // cols) * (tile_h + cap)
        if t is None:
            draw.rectangle([x, y + cap, x + tile_w - 1, y + cap + tile_h - 1], fill=(200, 200, 200))
        else:
            sheet.paste(t, (x, y + cap))
        draw.rectangle([x, y, x + tile_w - 1, y + cap - 1], fill=(colors[i] if colors else "black"))
        draw.text((x + 4, y + 4), str(label), fill="white")
    sheet.save(out)
    return out


__all__ = ["contact_sheet"]
