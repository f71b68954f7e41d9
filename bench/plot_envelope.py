"""The REMUS 100's trim envelope against rpm, for docs/remus100.md (issue 25, item 2).

For each rpm (50 apart, 500 to 1350: the propeller's 1500 less the default control
margin 0.1) and two ballasts (the default +7 N and the trials' +2.26 N): the least
level-turn radius to either side and the steepest straight dive and climb whose
commands stay within 0.9 of their bounds (``models.trims.envelope``, as
``GET /v1/vehicles/remus100/envelope`` answers it).  Prints the table and writes
``docs/remus100-envelope.png``.

Run: ``.venv/bin/python bench/plot_envelope.py``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.dynamics import DynamicsModel  # noqa: E402
from models.remus100 import (  # noqa: E402
    DEFAULT_NET_BUOYANCY_N,
    TRIAL_NET_BUOYANCY_N,
    remus100_actuators,
    remus100_vehicle,
)
from models.trims import EnvelopePoint, envelope  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "remus100-envelope.png"
RPMS = [float(r) for r in np.arange(500.0, 1350.0 + 1e-9, 50.0)]


def value(x: float | None) -> float:
    return math.nan if x is None else x


def main() -> None:
    results: dict[float, list[EnvelopePoint]] = {}
    for buoyancy in (DEFAULT_NET_BUOYANCY_N, TRIAL_NET_BUOYANCY_N):
        v = remus100_vehicle(buoyancy)
        model = DynamicsModel(v, remus100_actuators("remus100-fins", v))
        points = envelope(model, RPMS, control_margin=0.1)
        results[buoyancy] = points
        print(f"net buoyancy {buoyancy:+.2f} N, control margin 0.1")
        print("   rpm  level u  R stbd m  R port m  rate stbd  rate port  dive m/s  climb m/s")
        for p in points:
            if p.level.status != "trimmed" or p.note:
                print(f"  {p.rpm:4.0f}  none: {p.note[:70]}")
                continue
            s, o, d, c = p.starboard, p.port, p.dive, p.climb
            print(
                f"  {p.rpm:4.0f}  {np.linalg.norm(p.level.state[7:10]):7.3f}  "
                f"{value(s and s.radius_m):8.2f}  {value(o and o.radius_m):8.2f}  "
                f"{math.degrees(value(s and s.turn_rate_rad_s)):9.2f}  "
                f"{math.degrees(value(o and o.turn_rate_rad_s)):9.2f}  "
                f"{value(d and d.depth_rate_mps):8.3f}  {-value(c and c.depth_rate_mps):9.3f}"
            )
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for buoyancy, points in results.items():
        rpm = [p.rpm for p in points]
        style = "-" if buoyancy == DEFAULT_NET_BUOYANCY_N else "--"
        label = f"+{buoyancy:g} N"
        ax1.plot(rpm, [value(p.starboard and p.starboard.radius_m) for p in points],
                 "o" + style, color="C0", label=f"starboard, {label}")  # fmt: skip
        ax1.plot(rpm, [value(p.port and p.port.radius_m) for p in points],
                 "s" + style, color="C1", label=f"port, {label}")  # fmt: skip
        ax2.plot(rpm, [value(p.dive and p.dive.depth_rate_mps) for p in points],
                 "o" + style, color="C2", label=f"dive, {label}")  # fmt: skip
        ax2.plot(rpm, [-value(p.climb and p.climb.depth_rate_mps) for p in points],
                 "s" + style, color="C3", label=f"climb, {label}")  # fmt: skip
    ax1.set(xlabel="propeller (rpm)", ylabel="least level-turn radius (m)",
            title="turns within 0.9 of every bound")  # fmt: skip
    ax2.set(xlabel="propeller (rpm)", ylabel="steepest straight depth rate (m/s)",
            title="dives and climbs, |pitch| <= 30 deg")  # fmt: skip
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("remus100 with remus100-fins: trims against rpm (control margin 0.1)")
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
