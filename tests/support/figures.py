"""What a person sees of a matplotlib figure: its size in pixels, and the texts that overlap
a neighbour or are cut off (from their extents as drawn)."""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
from matplotlib.text import Text


def pixel_size(fig: plt.Figure, dpi: float) -> tuple[int, int]:
    width, height = fig.get_size_inches()
    return round(width * dpi), round(height * dpi)


def drawn_texts(fig: plt.Figure) -> list[Text]:
    """The visible, non-empty texts the figure draws: tick labels only for ticks within
    their axis's view (matplotlib keeps labels for ticks beyond it, and draws none)."""
    fig.canvas.draw()
    hidden = set()
    for ax in fig.axes:
        for axis, coordinate in ((ax.xaxis, 0), (ax.yaxis, 1)):
            lo, hi = sorted(axis.get_view_interval())
            for label in axis.get_ticklabels():
                where = label.get_position()[coordinate]
                if not lo - 1e-9 * abs(hi - lo) <= where <= hi + 1e-9 * abs(hi - lo):
                    hidden.add(id(label))
    return [t for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and id(t) not in hidden]


def text_flaws(fig: plt.Figure, tolerance: float = 1.0, margin: float = 1.0
               ) -> tuple[list[tuple[str, str]], list[str]]:
    """From one drawing of the figure: the pairs of texts whose boxes overlap by more than
    ``tolerance`` pixels each way, and the texts drawn (partly) more than ``margin`` pixels
    outside the figure (cut off in the saved image)."""
    texts = drawn_texts(fig)
    renderer = fig.canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    overlapping = []
    for (a, box_a), (b, box_b) in itertools.combinations(boxes, 2):
        width = min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0)
        height = min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0)
        if width > tolerance and height > tolerance:
            overlapping.append((a, b))
    width, height = fig.canvas.get_width_height()
    cut_off = [text for text, box in boxes
               if box.x0 < -margin or box.y0 < -margin or box.x1 > width + margin
               or box.y1 > height + margin]
    return overlapping, cut_off
