"""A figure of a sampled trajectory, as PNG.

The figure follows the paper's Figures 2 to 5: the path seen from above (east
against north) and from the side (north against depth, depth increasing
downwards), and each control against time.  matplotlib's object API with the Agg
canvas: no pyplot state, safe in the server's threads.
"""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from missions.exports.table import TrajectoryTable


def figure_png(table: TrajectoryTable, *, dpi: int = 100) -> bytes:
    """The path from above and from the side (the reference, and the nominal closed
    loop dashed where the table has it), and each control against time."""
    m = len(table.control_names)
    fig = Figure(figsize=(10, 4 + 2 * max(m, 1)), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1 + max(m, 1), 2, height_ratios=[2.2] + [1] * max(m, 1))
    north, east, down = table.position.T

    flown = table.closed_loop_position
    above = fig.add_subplot(grid[0, 0])
    above.plot(east, north, color="tab:blue", label="reference")
    if flown is not None:
        above.plot(flown[:, 1], flown[:, 0], "--", color="tab:orange", label="closed loop")
    above.plot(east[:1], north[:1], "o", color="tab:green", label="start")
    above.plot(east[-1:], north[-1:], "s", color="tab:red", label="goal")
    above.set_xlabel("east (m)")
    above.set_ylabel("north (m)")
    above.set_title("path from above")
    above.set_aspect("equal", adjustable="datalim")
    above.grid(True, alpha=0.3)
    above.legend(loc="best", fontsize="small")

    side = fig.add_subplot(grid[0, 1])
    side.plot(north, down, color="tab:blue")
    if flown is not None:
        side.plot(flown[:, 0], flown[:, 2], "--", color="tab:orange")
    side.plot(north[:1], down[:1], "o", color="tab:green")
    side.plot(north[-1:], down[-1:], "s", color="tab:red")
    side.set_xlabel("north (m)")
    side.set_ylabel("depth (m)")
    side.set_title("path from the side")
    if not side.yaxis_inverted():
        side.invert_yaxis()  # depth grows downwards, as in NED
    side.grid(True, alpha=0.3)

    if m == 0:
        empty = fig.add_subplot(grid[1, :])
        empty.text(0.5, 0.5, "no controls", ha="center", va="center")
        empty.set_axis_off()
    first = None
    for a in range(m):
        ax = fig.add_subplot(grid[1 + a, :], sharex=first)
        first = first or ax
        ax.plot(table.t_s, table.controls[:, a], color="tab:purple")
        for t in table.breaks_s:
            ax.axvline(t, color="0.6", linewidth=0.8, linestyle=":")
        unit = table.control_units[a]
        ax.set_ylabel(f"{table.control_names[a]} ({unit})" if unit else table.control_names[a])
        ax.grid(True, alpha=0.3)
        if a == m - 1:
            ax.set_xlabel("time (s)")
    if table.title:
        fig.suptitle(table.title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()
