"""The MuJoCo plant's judges: the thresholds of its contact checks, its contact modes, and
the settings a run reports (rabbit.mujoco.plant, the Python loop, and rabbit.mujoco.cloop,
the C loop, read them from here)."""

from __future__ import annotations

SLIP_SPEED = 0.02
"""[m/s] the stance foot's horizontal speed above which it slips (a held foot sphere rolls
at 0.1 mm per radian of tibia rotation: about 0.3 mm/s)."""
STRIKE_WINDOW = 2e-3
"""[s] after a touchdown the new stance foot's speed and load are not judged (the strike)."""
LIFTOFF_GRACE = 0.03
"""[s] a swing-foot contact behind the stance foot this soon after the step start is the
old stance foot lifting off, not a scuff."""
LIFT_HEIGHT = 1e-3
"""[m] the stance foot this high above the floor has left it."""
CONE_TOLERANCE = 1e-6
MAX_UNLOADED = 0.028
"""[s] contact "slip" and "report": the longest run of control ticks (after the strike window)
in which the stance foot may carry no load at all before the run ends as a fall
"normal_force" (with "strict" one such tick is a fall). A foot that leaves the floor by less
than LIFT_HEIGHT and carries load again within this time has hopped, not fallen: MuJoCo's
contact lands it, and the walker goes on from the measured state (docs/control.md). 28 ms is
2 sqrt(2 LIFT_HEIGHT / g) = 28.6 ms, the time of a ballistic hop LIFT_HEIGHT high, rounded
down; the rigid plant's flight judge is the same (the C core's max_flight, max_lift)."""
"""Relative slack on |F_t| <= mu F_n for MuJoCo's reported contact force."""
NO_TORQUE_LIMIT = 1e9
"""[N m] the motors' ctrl range when the scenario turns the torque limit off."""
MAX_SLIP = 0.02
"""[m] contact "slip": how far the stance foot may slide, in one stance, from where it
settled after the strike before the run ends as a fall "slip"."""
CONTACT_MODES = ("strict", "report", "slip")
"""strict: a slipping tick is a fall; report: slips are counted; slip: MuJoCo's contact
judges, slips are counted and a slide past MAX_SLIP is a fall."""


def settings(m, d_geom: int, h: float, dt, friction, torque_limit, contact, max_slip) -> dict:
    """MujocoOutput.settings: the MJCF options and thresholds a run used."""
    return {
        "timestep": h,
        "control_period": dt,
        "friction": friction,
        "torque_limit": torque_limit,
        "contact": contact,
        "solref": m.geom_solref[d_geom].tolist(),
        "solimp": m.geom_solimp[d_geom].tolist(),
        "slip_speed": SLIP_SPEED,
        "strike_window": STRIKE_WINDOW,
        "liftoff_grace": LIFTOFF_GRACE,
        "lift_height": LIFT_HEIGHT,
        "max_unloaded": MAX_UNLOADED,
        **({"max_slip": max_slip} if contact == "slip" else {}),
    }
