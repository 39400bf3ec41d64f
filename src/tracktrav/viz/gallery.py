"""A gallery of assessed states, like the paper's Fig. 10: one picture per state and a contact
sheet of all of them."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..progress import ProgressBar
from .render import View, fonts, save_png, state_image


def slug(title: str) -> str:
    """A file name stem from a title: lower case, words joined by '_'."""
    return re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_") or "state"


def write_gallery(entries, robot, folder, *, view: View = View(), backend: str = "auto",
                  columns: int = 3, progress: bool = False) -> tuple[list[Path], str]:
    """Write ``<folder>/<slug of title>.png`` for each entry and ``<folder>/gallery.png`` with all of
    them at half size under their titles; returns the paths (the sheet last) and the backend used.

    ``entries`` are (title, `Terrain`, `Assessment`) triples: a titled assessment on its terrain.
    ``progress`` shows a bar on stderr."""
    from PIL import Image, ImageDraw

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"gallery folder {folder} does not exist")
    if not entries:
        raise InputError("the gallery needs at least one state")
    paths, thumbs, used = [], [], ""
    with ProgressBar(len(entries), "pictures", progress) as bar:
        for title, terrain, assessment in entries:
            image, used, _ = state_image(terrain, robot, assessment, view=view, backend=backend)
            paths.append(save_png(image, folder / f"{slug(title)}.png"))
            thumb = Image.fromarray(image)
            thumbs.append((title, thumb.resize((thumb.width // 2, thumb.height // 2), Image.LANCZOS)))
            bar.update()
    size = 16
    _, bold = fonts(size)
    w = max(t.width for _, t in thumbs)
    h = max(t.height for _, t in thumbs) + int(size * 1.8)
    rows = -(-len(thumbs) // columns)
    sheet = Image.new("RGB", (columns * w, rows * h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for k, (title, thumb) in enumerate(thumbs):
        x0, y0 = (k % columns) * w, (k // columns) * h
        draw.text((x0 + size // 2, y0 + size // 3), title, fill=(20, 20, 20), font=bold)
        sheet.paste(thumb, (x0, y0 + int(size * 1.8)))
    paths.append(save_png(np.asarray(sheet), folder / "gallery.png"))
    return paths, used
