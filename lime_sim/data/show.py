"""A labelled pair as a figure: start and goal side by side, the label and the pose summary below."""

from __future__ import annotations

import textwrap
from pathlib import Path


def show_pair(data: str, index: int, out: str | None = None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lime_sim.data.dataset import LimeDataset

    rec, a, b = LimeDataset(data).record(index)
    lab = rec["label"]
    fig = plt.figure(figsize=(11, 5.6))
    for k, (img, title) in enumerate(((a, "start (current view)"), (b, "goal (next view)"))):
        ax = fig.add_axes((0.02 + 0.49 * k, 0.36, 0.47, 0.58))
        ax.imshow(img)
        ax.set_title(title)
        ax.axis("off")
    lines = [
        f"{rec['id']}  source={rec['source']}  activity={rec['activity']}  motion_type={lab['motion_type']}  "
        f"gain={lab['info_gain_present']}  quality={lab['quality_self_score']}",
        rec["pose_summary"],
        "caption_short: " + lab["caption_short"],
        "newly_visible: " + "; ".join(f"{v['item']} ({v['kind']}, {v['where_relative_to_current']})" for v in lab["newly_visible"]),
        "enhanced_views: " + "; ".join(f"{v['item']} ({v['change']})" for v in lab["enhanced_views"]),
        "spatial_anchor: " + lab["spatial_anchor"],
        "intentions: " + "; ".join(f"[{i['kind']}] {i['text']}" for i in lab["intentions"]),
        "held-out: " + "; ".join(f"[{i['kind']}] {i['text']}" for i in rec.get("heldout_intentions", [])),
    ]
    txt = "\n".join(textwrap.fill(s, 150, subsequent_indent="    ") for s in lines)
    fig.text(0.02, 0.33, txt, va="top", family="monospace", fontsize=7.5)
    path = out or str(Path(data) / "plots" / f"pair-{index}.png")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
