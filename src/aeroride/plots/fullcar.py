"""Figures of the full car: contact-load RMS and dynamic ride height per corner, modes with roll
and warp, and the seven-post rig (the four posts, their loads and the stepped-sine responses).

Every function takes result objects of :mod:`aeroride.core.fullcar` (SI inside), draws in
engineering units (mm, kN, N/mm, deg, Hz, km/h) and returns a
:class:`~matplotlib.figure.Figure` made by :func:`~aeroride.plots.style.new_figure`. The front
corners are drawn in blue, the rear in orange; left solid, right dashed.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from aeroride.plots.style import COLORS, FREQ_LABEL, GREY, SPEED_LABEL, new_figure, styled

__all__ = ["corner_rms", "modes", "ride_height", "rig_sine_response", "rig_time_history"]

CORNER_SHORT = ("FL", "FR", "RL", "RR")
CORNER_COLORS = (COLORS["front"], COLORS["front"], COLORS["rear"], COLORS["rear"])
CORNER_STYLES = ("-", "--", "-", "--")
CORNER_MARKERS = ("o", "x", "o", "x")
MODE_STYLE = {
    "heave": ("#2e7d32", "-"),
    "pitch": ("#6a3d9a", "-"),
    "roll": ("#d62728", "-"),
    "front wheel hop": (COLORS["front"], "-"),
    "front wheel tramp": (COLORS["front"], "--"),
    "rear wheel hop": (COLORS["rear"], "-"),
    "rear wheel tramp": (COLORS["rear"], "--"),
}


def _corners(ax, x, y, scale=1.0, **kw):
    for i, name in enumerate(CORNER_SHORT):
        ax.plot(x, y[:, i] * scale, color=CORNER_COLORS[i], ls=CORNER_STYLES[i], label=name, **kw)


def _legend(ax):
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)


@styled
def corner_rms(response, *, title: str = "") -> Figure:
    """Contact-load RMS per corner (top) and per axle, left + right (bottom), vs speed.

    ``response`` is a :class:`~aeroride.core.fullcar.FullResponseResult`.
    """
    fig, axes = new_figure(2, 1, figsize=(10.0, 7.0), sharex=True)
    v = response.speed_kph
    ax = axes[0, 0]
    _corners(ax, v, response.rms_corner, 1.0, lw=1.5)
    ax.set_ylabel("Contact-load RMS\nper corner [N]")
    ax.set_title(title or "Contact-load RMS per corner", loc="left", fontsize=10)
    _legend(ax)
    ax = axes[1, 0]
    for i, name in enumerate(("front", "rear")):
        ax.plot(v, response.rms_axle[:, i], color=COLORS[name], lw=1.5, label=f"{name} axle")
    ax.set_ylabel("Contact-load RMS\nper axle, L + R [N]")
    ax.set_xlabel(SPEED_LABEL)
    _legend(ax)
    for a in axes[:, 0]:
        a.set_ylim(bottom=0)
    return fig


@styled
def ride_height(stats, *, title: str = "") -> Figure:
    """Dynamic ride height above the road per corner vs speed: the quasi-static mean with a band
    of +-1 RMS (front axle, then rear; left solid, right dashed), the ground clearance, and the
    Gaussian probability of ground contact per corner (bottom).

    ``stats`` is a :class:`~aeroride.core.fullcar.clearance.FullRideHeightStats`.
    """
    from aeroride.core.clearance import GROUND_CONTACT_WARNING

    fig, axes = new_figure(3, 1, figsize=(10.0, 9.0), sharex=True)
    v = stats.speed_kph
    gap = stats.ground_clearance * 1e3
    for row, axle in enumerate(("front", "rear")):
        ax = axes[row, 0]
        for i in (2 * row, 2 * row + 1):
            mean, rms = stats.mean[:, i] * 1e3, stats.rms[:, i] * 1e3
            col, ls = CORNER_COLORS[i], CORNER_STYLES[i]
            ax.plot(v, mean, color=col, ls=ls, lw=1.5, label=f"{CORNER_SHORT[i]} mean")
            ax.plot(v, mean - rms, color=col, ls=ls, lw=0.8, alpha=0.8)
            ax.plot(v, mean + rms, color=col, ls=ls, lw=0.8, alpha=0.8)
            band = f"{CORNER_SHORT[i]} +- 1 RMS"
            ax.fill_between(v, mean - rms, mean + rms, color=col, alpha=0.10 if i % 2 else 0.18,
                            lw=0, label=band)  # fmt: skip
        ax.axhline(gap, color=GREY, ls=":", lw=1.2, label="ground clearance")
        ax.set_ylabel(f"{axle.capitalize()} ride height\nabove the road [mm]")
        _legend(ax)
    axes[0, 0].set_title(
        title or "Dynamic ride height per corner: quasi-static mean +- RMS on the road",
        loc="left", fontsize=10,
    )  # fmt: skip
    ax = axes[2, 0]
    _corners(ax, v, np.nan_to_num(stats.ground_contact_probability), 100.0, lw=1.5)
    ax.axhline(100 * GROUND_CONTACT_WARNING, color=GREY, ls=":", lw=1.2, label="warning (1 %)")
    ax.set_ylabel("P(ground contact)\nper corner [%]")
    ax.set_ylim(bottom=0)
    ax.set_xlabel(SPEED_LABEL)
    _legend(ax)
    return fig


@styled
def modes(modes_result, linear=None, *, title: str = "") -> Figure:
    """Natural frequencies of the seven named modes vs speed (the roll, and the two tramps
    whose anti-phase combination is the warp of the wheels); with ``linear`` (a
    :class:`~aeroride.core.fullcar.FullLinearModel`) a second panel of the body's roll stiffness
    on its suspension and the warp stiffness at the wheels vs speed."""
    from aeroride.core.conventions import to_kph

    rows = 1 if linear is None else 2
    fig, axes = new_figure(rows, 1, figsize=(10.0, 3.8 * rows + 0.6), sharex=True)
    v = to_kph(modes_result.speed)
    ax = axes[0, 0]
    for j, name in enumerate(modes_result.names):
        col, ls = MODE_STYLE.get(name, (GREY, ":"))
        ax.plot(v, modes_result.frequency[:, j], color=col, ls=ls, lw=1.5, label=name)
    ax.set_ylabel("Natural frequency [Hz]")
    ax.set_ylim(bottom=0)
    ax.set_title(
        title or "Modes of the full car (warp: the two tramps in anti-phase)", loc="left",
        fontsize=10,
    )  # fmt: skip
    _legend(ax)
    if linear is not None:
        from aeroride.core.fullcar.linear import warp_stiffness

        ax = axes[1, 0]
        ax.plot(v, warp_stiffness(linear) * 1e-3, color="k", lw=1.5, label="warp (left axis)")
        ax.set_ylabel("Warp stiffness at the wheels,\nbody free [N/mm]")
        ax.set_ylim(bottom=0)
        red = MODE_STYLE["roll"][0]
        roll = (linear.K - linear.K_aero)[:, 2, 2]  # body roll, wheels held [N*m/rad]
        twin = ax.twinx()
        twin.plot(v, roll * np.pi / 180 * 1e-3, color=red, lw=1.5, label="roll (right axis)")
        twin.set_ylabel("Roll stiffness of the body on\nits suspension [kN*m/deg]", color=red)
        twin.set_ylim(bottom=0)
        twin.tick_params(axis="y", colors=red)
        lines = ax.get_lines() + twin.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", frameon=False)
    axes[-1, 0].set_xlabel(SPEED_LABEL)
    return fig


def _window(run, window):
    t = run.sim.time
    if window is None:
        window = (0.0, min(4.0, t[-1])) if run.kind in ("road", "profile") else (t[0], t[-1])
    return (t >= window[0]) & (t <= window[1])


@styled
def rig_time_history(run, *, window: tuple[float, float] | None = None, title: str = "") -> Figure:
    """One rig run (:class:`~aeroride.core.fullcar.rig.RigRun`): the four posts, the ride
    heights above them, the four contact loads and the body's pitch and roll vs time.

    ``window`` [s] limits the time axis (default: the first 4 s of a road run, all of a kerb).
    Dashed horizontal lines: the quasi-static values at that speed.
    """
    sel = _window(run, window)
    s = run.sim
    t = s.time[sel]
    fig, axes = new_figure(4, 1, figsize=(10.0, 10.0), sharex=True)
    ax_u, ax_h, ax_f, ax_b = axes[:, 0]
    _corners(ax_u, t, s.road[sel], 1e3, lw=1.2)
    ax_u.set_ylabel("Post [mm]")
    _corners(ax_h, t, s.ride_height[sel], 1e3, lw=1.2)
    _corners(ax_f, t, s.contact_load[sel], 1e-3, lw=1.2)
    for i in range(4):
        col = CORNER_COLORS[i]
        ax_h.axhline(run.equilibrium_ride_height[i] * 1e3, color=col, ls=":", lw=0.8)
        ax_f.axhline(run.equilibrium_contact[i] * 1e-3, color=col, ls=":", lw=0.8)
    ax_h.axhline(0.0, color="k", lw=0.8)
    ax_h.set_ylabel("Ride height\nabove the post [mm]")
    ax_f.axhline(0.0, color="k", lw=0.8)
    ax_f.set_ylabel("Contact load [kN]")
    ax_b.plot(t, np.degrees(s.q[sel, 1] - s.q[0, 1]), color=MODE_STYLE["pitch"][0], label="pitch")
    ax_b.plot(t, np.degrees(s.q[sel, 2] - s.q[0, 2]), color=MODE_STYLE["roll"][0], label="roll")
    ax_b.set_ylabel("Body attitude from\nquasi-static [deg]")
    ax_b.set_xlabel("Time [s]")
    off = (s.contact_load <= 0).mean(axis=0)
    desc = getattr(run.input, "description", "") or run.kind
    ax_u.set_title(
        title or f"Seven-post rig: {desc} at {s.speed * 3.6:.0f} km/h, aero {run.aero.mode}\n"
        f"tyre off the ground (FL FR RL RR): {' '.join(f'{x:.1%}' for x in off)}; "
        "dotted: quasi-static",
        loc="left",
        fontsize=9,
    )  # fmt: skip
    for ax in axes[:, 0]:
        _legend(ax)
    return fig


@styled
def rig_sine_response(
    res: dict, *, linear: dict | None = None, lever=None, title: str = ""
) -> Figure:
    """Stepped-sine responses per unit post motion vs frequency: body gains (heave-pitch
    coupling of the heave posts, roll of the roll posts) and the four corner loads under the
    heave, roll and warp posts. ``linear``: the linear model's (``rig.linear_sines``), dashed.
    ``lever`` = (L/2, t/2) [m] turns the angles into motion at the wheels.
    """
    fig, axes = new_figure(2, 2, figsize=(11.0, 7.5), sharex=True)
    half_l, half_t = lever if lever is not None else (1.0, 1.0)
    ax = axes[0, 0]
    for name, j, scale, label in (("heave", 1, half_l, "heave posts: |phi/u| L/2"),
                                  ("pitch", 1, half_l, "pitch posts: |phi/u| L/2"),
                                  ("roll", 2, half_t, "roll posts: |theta/u| t/2")):  # fmt: skip
        if name not in res:
            continue
        col = MODE_STYLE[name if name != "heave" else "heave"][0]
        ax.plot(res[name].freq, np.abs(res[name].q[:, j]) * scale, "o-", color=col, ms=3,
                label=label)  # fmt: skip
        if linear is not None and name in linear:
            ax.plot(linear[name].freq, np.abs(linear[name].q[:, j]) * scale, color=col, ls="--",
                    lw=0.9)  # fmt: skip
    ax.set_ylabel("Body motion at the wheels\nper post motion [-]")
    default = "Seven-post rig: stepped sines" + (" (dashed: linear model)" if linear else "")
    ax.set_title(title or default, loc="left", fontsize=10)
    _legend(ax)
    for ax, name in ((axes[0, 1], "heave"), (axes[1, 0], "roll"), (axes[1, 1], "warp")):
        if name not in res:
            ax.set_visible(False)
            continue
        r = res[name]
        for i, c in enumerate(CORNER_SHORT):
            ax.plot(r.freq, np.abs(r.contact_load[:, i]) * 1e-3, marker=CORNER_MARKERS[i],
                    ls=CORNER_STYLES[i], color=CORNER_COLORS[i], ms=4, label=c)  # fmt: skip
            if linear is not None and name in linear:
                ax.plot(linear[name].freq, np.abs(linear[name].contact_load[:, i]) * 1e-3,
                        color=CORNER_COLORS[i], ls=":", lw=0.9)  # fmt: skip
        ax.set_ylabel(f"Contact load per post\nmotion, {name} posts [N/mm]")
        _legend(ax)
    for ax in axes.ravel():
        ax.set_xscale("log")
    for ax in axes[1]:
        ax.set_xlabel(FREQ_LABEL)
    return fig
