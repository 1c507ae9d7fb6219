"""Contact sheets of per-episode pictures (navigation top-downs)."""

import numpy as np
import pytest
from PIL import Image

from lime_sim.viz.sheet import contact_sheet


def test_contact_sheet_tiles_scales_labels_and_greys_out_missing_pictures(tmp_path):
    paths = []
    for i, (w, h) in enumerate([(100, 50), (200, 100), (60, 60)]):
        p = tmp_path / f"{i}.png"
        Image.fromarray(np.full((h, w, 3), 255 if i else 0, np.uint8)).save(p)
        paths.append(str(p))
    paths.append(str(tmp_path / "missing.png"))
    out = contact_sheet(paths, ["a", "b", "c", "d"], str(tmp_path / "s.png"), cols=3, tile_w=40,
                        colors=["green", "red", "green", "red"])
    im = np.asarray(Image.open(out).convert("RGB"))
    # 3 columns of 40 px; tallest tile 40 px (the square one) + a 22 px caption strip; 2 rows
    assert im.shape == (2 * (40 + 22), 3 * 40, 3)
    assert (im[22 + 5, 5] == 0).all()  # the first picture (black) sits under its caption
    assert tuple(im[62 + 22 + 10, 10]) == (200, 200, 200)  # the missing one is a grey tile
    assert tuple(im[2, 39]) == (0, 128, 0)  # a green caption strip (no text at its right end)
    with pytest.raises(ValueError, match="same length"):
        contact_sheet(paths, ["a"], str(tmp_path / "x.png"))
    with pytest.raises(ValueError, match="no pictures"):
        contact_sheet([], [], str(tmp_path / "x.png"))
