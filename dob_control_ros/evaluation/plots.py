"""Plot machinery every system's figures use: an Agg canvas figure (no pyplot, no display, no global
state), saving, the "no data" mark and the shaded metrics window."""
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def as_array(x):
    return np.asarray([] if x is None else x, dtype=float).ravel()


def new_figure(nrows=1, ncols=1, figsize=(7.0, 4.5), **kw):
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def save_figure(fig, path):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, format='png')
    return str(path)


def mark_no_data(ax, what):
    ax.text(0.5, 0.5, f'no {what}', ha='center', va='center', transform=ax.transAxes)


def window_span(window_start_s, t, window_end_s=None):
    """(start, end) of the metrics window to shade, or None: it ends where the metrics end (the controller's
    last command), not at the last sample drawn (the plant coasts on after it while the run shuts down)."""
    t = as_array(t)
    if window_start_s is None or not np.isfinite(window_start_s) or not t.size:
        return None
    end = float(np.max(t))
    if window_end_s is not None and np.isfinite(window_end_s):
        end = min(end, float(window_end_s))
    return float(window_start_s), end


def shade_window(ax, window_start_s, t, window_end_s=None):
    span = window_span(window_start_s, t, window_end_s)
    if span is not None:
        ax.axvspan(*span, color='tab:green', alpha=0.08, label='check window')
