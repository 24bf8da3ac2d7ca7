"""Figures of the analysis, after the seed paper's Figures 5-14, for any car.

Every function takes result objects (SI inside) and an optional axes, draws in engineering units
(km/h, mm, N, N/mm, Hz) and returns the :class:`~matplotlib.figure.Figure`, in the style of
:mod:`aeroride.plots.style`: the front axle in blues, the rear in oranges/reds; where several
speeds are drawn, darker is faster (seed Figs. 7 and 9). Without ``ax`` the figure is made by
:func:`~aeroride.plots.style.new_figure` (no pyplot unless the caller uses it interactively).

matplotlib is imported by the plots and the report only (the physics core never imports it).

References
----------
The seed paper, "A Road-Holding Index Based on Ride Dynamics for High-Downforce Racing Cars",
Figures 5, 6, 7, 9, 10, 13 and 14.
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
from matplotlib import ticker as mticker
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from aeroride.core.conventions import to_kph
from aeroride.core.quasistatic import AXLES
from aeroride.core.response import LIFT_OFF_WARNING
from aeroride.plots.style import (
    CMAPS,
    COLORS,
    FREQ_LABEL,
    GREY,
    MODE_COLORS,
    SETTING_COLORS,
    SPEED_LABEL,
    STYLE,
    UNSTABLE,
    new_figure,
)
from aeroride.plots.style import styled as _styled

__all__ = [
    "COLORS",
    "FIGURES",
    "STYLE",
    "aero_coefficients",
    "all_figures",
    "axle_rates",
    "contact_load_psd",
    "contact_load_rms",
    "downforce",
    "frf_magnitude",
    "modes",
    "pick_speeds",
    "rhpi_bars",
    "rhpi_compare",
    "ride_heights",
    "stability",
]


def _axes(ax, n: int, *, figsize, ncols: int | None = None, **kw):
    """The caller's axes (one, or a sequence of ``n``) or new ones; returns (fig, list)."""
    if ax is None:
        ncols = n if ncols is None else ncols
        fig, axes = new_figure((n + ncols - 1) // ncols, ncols, figsize=figsize, **kw)
        return fig, list(axes.ravel())[:n]
    axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
    if len(axes) != n:
        raise ValueError(f"expected {n} axes, got {len(axes)}")
    return axes[0].figure, axes


def _mark_speed(ax, v_kph, color, label=None, style="--"):
    if v_kph is not None:
        ax.axvline(v_kph, color=color, linestyle=style, linewidth=1.1, alpha=0.9, label=label)


def _mark_unstable(ax, speed_kph, unstable, label: str | None = "unstable (RHP root)"):
    """Shade the speeds where the linear model is unstable (each grid speed +- half a step)."""
    unstable = np.asarray(unstable, bool)
    if not unstable.any():
        return
    v = np.asarray(speed_kph, float)
    half = np.diff(v).min() / 2 if v.size > 1 else 1.0
    for k in np.flatnonzero(unstable):
        ax.axvspan(v[k] - half, v[k] + half, color=UNSTABLE, alpha=0.18, lw=0, label=label)
        label = None


def pick_speeds(speed_kph, valid=None, count: int = 5, speeds_kph=None) -> np.ndarray:
    """Indices of the grid speeds to draw: nearest to ``speeds_kph`` or ``count`` evenly spaced.

    The default targets are top/count, 2*top/count, ..., top (50 to 250 km/h on a 0-250 grid),
    skipping speeds where the response is not valid; duplicates are dropped.
    """
    v = np.asarray(speed_kph, float)
    ok = np.ones(v.size, bool) if valid is None else np.asarray(valid, bool)
    ok = ok & (v > 0)
    if not ok.any():
        return np.array([], int)
    if speeds_kph is None:
        top = v[ok].max()
        speeds_kph = np.linspace(top / count, top, count)
    cand = np.flatnonzero(ok)
    idx = [cand[np.argmin(np.abs(v[cand] - t))] for t in np.atleast_1d(speeds_kph)]
    return np.array(sorted(set(idx)), int)


def _shades(cmap: str, n: int):
    cm = mpl.colormaps[cmap]
    return [cm(x) for x in (np.linspace(0.4, 1.0, n) if n > 1 else [0.85])]


# --- quasi-static (seed Figs. 5, 6, 13) --------------------------------------------------------


@_styled
def ride_heights(sweep, ax=None) -> Figure:
    """Dynamic ride heights, suspension travel and tyre deflection vs speed (seed Fig. 5).

    Three panels, front and rear in each; the bump-stop contact speeds (vertical dashed lines),
    the ground clearance and the bump-stop gaps at the wheel (dotted) are marked.
    """
    fig, axes = _axes(ax, 3, figsize=(12, 4.2))
    v = sweep.speed_kph
    car = sweep.car
    panels = (
        (sweep.ride_height, "Ride height [mm]", "Dynamic ride height"),
        (sweep.wheel_travel, "Suspension travel at the wheel [mm]", "Suspension travel"),
        (sweep.tyre_deflection, "Tyre deflection [mm]", "Tyre deflection"),
    )
    contact = sweep.bump_stop_contact_speed
    for a, (arr, ylabel, title) in zip(axes, panels, strict=True):
        for i, axle in enumerate(AXLES):
            a.plot(v, arr[:, i] * 1e3, color=COLORS[axle], label=axle)
        for i, axle in enumerate(AXLES):
            c = None if contact[i] is None else to_kph(contact[i])
            lab = None if c is None else f"{axle} bump-stop contact, {c:.0f} km/h"
            _mark_speed(a, c, COLORS[axle], lab)
        if sweep.ground_contact_speed is not None:
            g = to_kph(sweep.ground_contact_speed)
            _mark_speed(a, g, "k", f"ground contact, {g:.0f} km/h", style="-")
            a.axvspan(g, v[-1], color=GREY, alpha=0.15, lw=0, label="on the ground: not physical")
        a.set(xlabel=SPEED_LABEL, ylabel=ylabel, title=title)
        a.set_xlim(v[0], v[-1])
    axes[0].axhline(
        car.ground_clearance * 1e3, color=GREY, ls=":", lw=1.2, label="ground clearance"
    )
    for i, axle in enumerate(AXLES):
        e = (car.front, car.rear)[i].springs[0]
        if e.bump_stop is not None:
            axes[1].axhline(
                e.wheel_gap * 1e3,
                color=COLORS[axle],
                ls=":",
                lw=1.2,
                label=f"{axle} bump-stop gap at the wheel",
            )
    if ax is None:  # one legend under the panels, so that no curve is hidden
        seen: dict[str, object] = {}
        for a in axes:
            for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
                seen.setdefault(lab, h)
        fig.legend(seen.values(), seen.keys(), loc="outside lower center", ncol=4)
    else:
        for a in axes:
            a.legend(loc="best")
    return fig


@_styled
def aero_coefficients(sweep, ax=None) -> Figure:
    """Downforce coefficient Cz, aero balance (front share) and Cm vs speed (seed Fig. 6).

    Cz is the downforce coefficient on the reference area; Cm the pitch-moment coefficient about
    the front-axle ground point, nose-up positive (``SweepResult.cm``).
    """
    fig, axes = _axes(ax, 3, figsize=(12, 3.8))
    v = sweep.speed_kph
    k = "#333333"
    axes[0].plot(v, sweep.cz, color=k, label="Cz (total)")
    j = int(np.nanargmax(sweep.cz))
    axes[0].plot(v[j], sweep.cz[j], "o", color=k, ms=5, label=f"peak at {v[j]:.0f} km/h")
    axes[0].set(ylabel="Downforce coefficient Cz [-]", title="Downforce coefficient")
    axes[1].plot(v, sweep.balance * 100, color=COLORS["front"], label="front share of downforce")
    axes[1].set(ylabel="Aero balance, front [%]", title="Aero balance")
    axes[2].plot(v, sweep.cm, color=k, label="Cm about the front axle, nose-up +")
    axes[2].set(ylabel="Pitch-moment coefficient Cm [-]", title="Pitch-moment coefficient")
    contact = sweep.bump_stop_contact_speed
    for a in axes:
        for i, axle in enumerate(AXLES):
            c = None if contact[i] is None else to_kph(contact[i])
            _mark_speed(a, c, COLORS[axle], None if c is None else f"{axle} bump-stop contact")
        a.set(xlabel=SPEED_LABEL)
        a.set_xlim(v[0], v[-1])
        a.ticklabel_format(axis="y", useOffset=False)
        a.legend(loc="best")
    cz = np.asarray(sweep.cz, dtype=float)
    if np.isfinite(cz).any():
        _min_span(axes[0], CZ_MIN_HALF_SPAN * abs(float(np.nanmean(cz))))
    _min_span(axes[1], BALANCE_MIN_HALF_SPAN)
    return fig


CZ_MIN_HALF_SPAN = 0.10  # [-] the Cz axis spans at least +-10 % of the mean Cz
BALANCE_MIN_HALF_SPAN = 3.0  # [points of %] the balance axis spans at least +-3 points


def _min_span(a, half: float) -> None:
    """Widen the y axis to at least ``half`` either side of its middle, so that a small change
    (a 3 % Cz change, half a point of balance) does not fill the axes."""
    lo, hi = a.get_ylim()
    if half > 0 and hi - lo < 2 * half:
        mid = (lo + hi) / 2
        a.set_ylim(mid - half, mid + half)


@_styled
def downforce(sweep, ax=None) -> Figure:
    """Downforce vs speed: total and on each axle [N]."""
    fig, (a,) = _axes(ax, 1, figsize=(6.5, 4.2))
    v = sweep.speed_kph
    a.plot(v, sweep.downforce, color="#333333", label="total")
    for i, axle in enumerate(AXLES):
        a.plot(v, sweep.axle_downforce[:, i], color=COLORS[axle], label=f"{axle} axle")
    a.set(xlabel=SPEED_LABEL, ylabel="Downforce [N]", title="Downforce")
    a.set_xlim(v[0], v[-1])
    a.set_ylim(bottom=0)
    a.legend(loc="upper left")
    return fig


@_styled
def axle_rates(sweep, ax=None) -> Figure:
    """Tangent suspension wheel rate of each axle vs speed, tyre rates for reference (Fig. 13)."""
    fig, (a,) = _axes(ax, 1, figsize=(6.5, 4.2))
    v = sweep.speed_kph
    for i, axle in enumerate(AXLES):
        a.plot(v, sweep.axle_rate[:, i] * 1e-3, color=COLORS[axle], label=f"{axle} suspension")
    for i, axle in enumerate(AXLES):
        a.axhline(
            sweep.tyre_rate[i] * 1e-3, color=COLORS[axle], ls="--", lw=1.2, label=f"{axle} tyres"
        )
    contact = sweep.bump_stop_contact_speed
    for i, axle in enumerate(AXLES):
        c = None if contact[i] is None else to_kph(contact[i])
        _mark_speed(a, c, COLORS[axle], None if c is None else f"{axle} bump-stop contact", ":")
    a.set(
        xlabel=SPEED_LABEL,
        ylabel="Axle rate at the wheels, both corners [N/mm]",
        title="Axle stiffness (tangent wheel rate)",
    )
    a.set_xlim(v[0], v[-1])
    a.set_ylim(bottom=0)
    if ax is None:  # below the axes, off the curves (a step sits where a legend would)
        handles, labels = a.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=3)
    else:
        a.legend(loc="best", ncol=2)
    return fig


# --- frequency domain (seed Figs. 7, 9) ---------------------------------------------------------


def _per_speed(resp, values, ylabel, title, ax, speeds_kph, count, scale, logy):
    fig, axes = _axes(ax, 2, figsize=(12, 4.4), sharey=ax is None)
    v = resp.speed_kph
    idx = pick_speeds(v, resp.valid, count, speeds_kph)
    for i, (a, axle) in enumerate(zip(axes, AXLES, strict=True)):
        for k, c in zip(idx, _shades(CMAPS[axle], idx.size), strict=True):
            a.plot(resp.freq, values[k, :, i] * scale, color=c, lw=1.5, label=f"{v[k]:.0f} km/h")
        a.set_xscale("log")
        if logy:
            a.set_yscale("log")
        a.set_xlim(resp.freq[0], resp.freq[-1])
        a.set(xlabel=FREQ_LABEL, ylabel=ylabel, title=f"{axle.capitalize()} tyre: {title}")
        a.legend(title="speed (darker: faster)", loc="best")
        a.tick_params(labelleft=True)
    if logy:
        _major_decades_only(axes)
    return fig


def _major_decades_only(axes, decades: float = 3.0) -> None:
    """No minor ticks on log y-axes spanning more than ``decades``: eight unlabelled marks per
    decade over several decades add clutter, and each tick costs a draw of its own."""
    for a in axes:
        lo, hi = a.get_ylim()  # autoscaled to the curves drawn
        if lo > 0 and np.log10(hi / lo) > decades:
            a.yaxis.set_minor_locator(mticker.NullLocator())


@_styled
def frf_magnitude(resp, ax=None, *, speeds_kph=None, count: int = 5) -> Figure:
    """Contact-load FRF magnitude |H| [N/mm] vs frequency at several speeds (seed Fig. 7).

    H is the contact-load response to the front road input with the rear input delayed by
    L/V (seed eq. 7), so the wheelbase filter's notches are visible; log frequency axis.
    """
    return _per_speed(
        resp,
        np.abs(resp.h),
        "|H| contact load / road input [N/mm]",
        "contact-load FRF",
        ax,
        speeds_kph,
        count,
        1e-3,
        True,
    )


@_styled
def contact_load_psd(resp, ax=None, *, speeds_kph=None, count: int = 5) -> Figure:
    """Contact-load PSD ("inertance" in the seed) [N^2/Hz] vs frequency (seed Fig. 9).

    The FRF squared times the road PSD at that speed (ISO 8608 by default); log-log axes.
    """
    return _per_speed(
        resp,
        resp.psd,
        "Contact-load PSD [N²/Hz]",
        "contact-load PSD",
        ax,
        speeds_kph,
        count,
        1.0,
        True,
    )


# --- RMS, RHPI, modes (seed Figs. 10, 14; new) ---------------------------------------------------


def _window_label(lo: float, hi: float, v0: float, v1: float) -> tuple[float, str]:
    """Where a circuit's window label goes [km/h] and its text: the middle of the part of the
    window inside the analysed speeds ``v0``-``v1`` [km/h], or of the axis when none is (a label
    outside the axes would make the layout shrink the axes to nothing)."""
    text = f"{lo:.0f}-{hi:.0f} km/h"
    a, b = max(lo, v0), min(hi, v1)
    if a < b:
        return (a + b) / 2, text
    return (v0 + v1) / 2, f"{text} (outside the analysed speeds)"


@_styled
def contact_load_rms(resp, circuits=(), ax=None, *, lift_off: bool = True) -> Figure:
    """Contact-load RMS vs speed, front and rear, with the circuits' speed windows (seed Fig. 10).

    The windows are shaded, one bar per circuit, in a strip under the curves (the RHPI is the
    integral of each curve over its window); six overlapping windows shaded on the curves
    themselves would be unreadable. Speeds where the RMS is not valid (unstable or on
    the ground) are shaded red. With ``lift_off``, the RMS at which a Gaussian contact load is
    negative ``LIFT_OFF_WARNING`` (1 %) of the time is drawn dotted, the mean load over
    ``ndtri(0.99)`` = 2.33: above it the analysis warns of tyre lift-off.

    ``ax`` is one axes (curves only) or two (curves, window strip).
    """
    circuits = tuple(circuits)
    if ax is None and not circuits:  # no windows: one axes with its own speed axis
        fig, axs = new_figure(1, 1, figsize=(9, 4.4))
        a, strip = axs[0, 0], None
    elif ax is None:
        n = len(circuits)
        fig, axs = new_figure(
            2,
            1,
            figsize=(9, 4.4 + 0.22 * n),
            sharex=True,
            gridspec_kw={"height_ratios": [4.4, 0.5 + 0.22 * n]},
        )
        a, strip = axs[0, 0], axs[1, 0]
    else:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        a, strip = axes[0], (axes[1] if len(axes) > 1 else None)
        fig = a.figure
    v = resp.speed_kph
    rms = resp.rms
    for i, axle in enumerate(AXLES):
        a.plot(v, rms[:, i], color=COLORS[axle], marker="o", ms=2.5, label=f"{axle} tyre RMS")
    if lift_off:
        from scipy.special import ndtri

        load = resp.linear.sweep.contact_load
        z = float(ndtri(1.0 - LIFT_OFF_WARNING))  # the mean load is z RMS above zero
        for i, axle in enumerate(AXLES):
            a.plot(
                v,
                load[:, i] / z,
                color=COLORS[axle],
                ls=":",
                lw=1.2,
                label=f"{axle}: RMS of {LIFT_OFF_WARNING:.0%} lift-off",
            )
    _mark_unstable(a, v, ~resp.valid, "no valid RMS (unstable or grounded)")
    a.set(ylabel="Contact-load RMS [N]", title="Tyre contact-load RMS")
    a.set_xlim(v[0], v[-1])
    a.set_ylim(bottom=0)
    a.legend(loc="upper left", ncol=2)
    if strip is None or not circuits:
        a.set_xlabel(SPEED_LABEL)
        return fig
    for k, c in enumerate(circuits):
        lo, hi = to_kph(c.v_min), to_kph(c.v_max)
        strip.barh(k, hi - lo, left=lo, height=0.72, color="#b9b9b9", label=c.name, gid=c.name)
        x, text = _window_label(lo, hi, v[0], v[-1])
        strip.text(x, k, text, ha="center", va="center", fontsize=8, clip_on=True)
    strip.set_yticks(range(len(circuits)), [c.name for c in circuits])
    strip.set_ylim(len(circuits) - 0.5, -0.5)
    strip.grid(axis="y", visible=False)
    strip.set(xlabel=SPEED_LABEL)
    strip.set_title("Circuit speed windows", fontsize=9, loc="left")
    return fig


@_styled
def rhpi_bars(rhpi, ax=None) -> Figure:
    """RHPI per circuit, front, rear and average [kN·km/h] as grouped bars (seed Fig. 14).

    The RHPI is the integral of the contact-load RMS over the circuit's window; lower is better.
    """
    fig, (a,) = _axes(ax, 1, figsize=(max(6.5, 1.3 * len(rhpi.circuits) + 2.5), 4.2))
    x = np.arange(len(rhpi.circuits))
    w = 0.27
    colors = (COLORS["front"], COLORS["rear"], "#555555")
    for j, (col, color) in enumerate(zip(rhpi.COLUMNS, colors, strict=True)):
        bars = a.bar(x + (j - 1) * w, rhpi.index[:, j] * 1e-3, w, color=color, label=col)
        a.bar_label(bars, fmt="%.0f", fontsize=7, padding=1)
    a.set_xticks(x, [c.name for c in rhpi.circuits])
    a.set(ylabel="RHPI [kN·km/h]", title="Road Holding Performance Index (lower is better)")
    a.grid(axis="x", visible=False)
    a.set_ylim(0, 1.2 * max(float(np.nanmax(rhpi.index)) * 1e-3, 1e-9))
    a.legend(loc="upper left", ncol=3)
    return fig


@_styled
def rhpi_compare(results, ax=None) -> Figure:
    """RHPI of several car settings side by side, front, rear and average panels (seed Fig. 14).

    ``results`` maps a setting's label to its :class:`~aeroride.RhpiResult`; all must hold the
    same circuits. Within each circuit one bar per setting, in the order given (the first is
    usually the baseline, drawn grey).
    """
    results = dict(results)
    if not results:
        raise ValueError("rhpi_compare: no results")
    first = next(iter(results.values()))
    names = [c.name for c in first.circuits]
    for label, r in results.items():
        if [c.name for c in r.circuits] != names:
            raise ValueError(f"rhpi_compare: {label!r} has other circuits than the first result")
    n = len(results)
    fig, axes = _axes(ax, 3, figsize=(12, 4.2), sharey=ax is None)
    palette = SETTING_COLORS
    x = np.arange(len(names))
    w = 0.8 / n
    for j, (a, col) in enumerate(zip(axes, first.COLUMNS, strict=True)):
        for k, (label, r) in enumerate(results.items()):
            a.bar(
                x + (k - (n - 1) / 2) * w,
                r.index[:, j] * 1e-3,
                w,
                color=palette[k % len(palette)],
                label=label,
            )
        a.set_xticks(x, names)
        a.grid(axis="x", visible=False)
        a.set(title=f"RHPI, {col}", ylabel="RHPI [kN·km/h]")
        a.tick_params(labelleft=True)
    handles, labels = axes[0].get_legend_handles_labels()
    if ax is None:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(n, 6))
    else:
        axes[0].legend(loc="lower left")
    return fig


@_styled
def modes(md, ax=None) -> Figure:
    """Natural frequencies [Hz] and damping ratios [-] of the four modes vs speed.

    Speeds with a root in the right half plane (unstable: aero divergence or flutter, the
    onset of porpoising) are shaded red; zero damping is drawn as a line.
    """
    fig, axes = _axes(ax, 2, figsize=(12, 4.2))
    v = md.speed_kph
    from aeroride.core.stability import overdamped

    freq = np.where(np.isfinite(md.frequency), md.frequency, np.nan)
    zeta = np.where(np.isfinite(md.damping_ratio), md.damping_ratio, np.nan)
    slow = overdamped(md)
    handles = []
    for j, (name, color) in enumerate(zip(md.names, MODE_COLORS, strict=True)):
        # the whole curve (labelled) dotted, solid over it where the mode oscillates: dotted is
        # left where it is two real roots (overdamped)
        for a, y in ((axes[0], freq[:, j]), (axes[1], zeta[:, j])):
            dots = slow[:, j].any()
            a.plot(v, y, color=color, label=name, ls=":" if dots else "-", lw=1.6)
            if dots:
                a.plot(v, _where(y, ~slow[:, j]), color=color)
        handles.append(Line2D([], [], color=color, label=name))
    axes[1].axhline(0.0, color="k", lw=0.9)
    for a in axes:
        _mark_unstable(a, v, md.unstable)
        a.set_xlim(v[0], v[-1])
        a.set_xlabel(SPEED_LABEL)
    labels = list(md.names)
    if ax is None:
        fig.legend(handles, labels, loc="outside lower center", ncol=len(labels))
    else:
        axes[0].legend(handles, labels, loc="best", ncol=2)
    title = "Mode frequencies" + ("; dotted: overdamped, no oscillation" if slow.any() else "")
    axes[0].set(ylabel="Undamped natural frequency [Hz]", title=title)
    axes[0].set_ylim(bottom=0)
    stable = "" if md.unstable.any() else f" (stable at every speed to {v[-1]:.0f} km/h)"
    axes[1].set(ylabel="Damping ratio ζ [-]", title="Mode damping ratios" + stable)
    return fig


def _where(y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``y`` where ``mask``, NaN elsewhere (a line with gaps)."""
    return np.where(mask, y, np.nan)


@_styled
def stability(md, circuits=(), ax=None, v_physical=None) -> Figure:
    """The aero-stability index's inputs: the body-mode damping ratio vs speed and, below, the
    speeds each circuit is driven at with its index S (docs/optimisation.md).

    Top: the heave and pitch damping ratios (thin) and the body damping ``zeta_body`` (the
    smaller of them, the least damped mode of all where the model is unstable); the reference
    ratio 0.3 dashed, zero solid; unstable speeds shaded red and the onset of instability marked.
    Bottom: each circuit's speeds (where its time-at-speed distribution has time), the top speed
    plus the 20 % margin as a tick, and S.

    ``ax`` is one axes (the curves only) or two (curves, circuit strip); ``v_physical`` [m/s]
    the last physical speed (the quasi-static ground contact), where the margin's search stops.
    """
    from aeroride.core.stability import (
        BODY_MODES,
        MARGIN_REF,
        ZETA_REF,
        body_damping,
        circuit_span,
    )

    circuits = tuple(circuits)
    if ax is None:
        n = max(len(circuits), 1)
        fig, axs = new_figure(
            2,
            1,
            figsize=(9, 4.2 + 0.24 * n),
            sharex=True,
            gridspec_kw={"height_ratios": [4.2, 0.5 + 0.24 * n]},
        )
        a, strip = axs[0, 0], axs[1, 0]
        if not circuits:
            strip.set_visible(False)
    else:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        a, strip = axes[0], (axes[1] if len(axes) > 1 else None)
        fig = a.figure
    v = md.speed_kph
    zeta = np.where(np.isfinite(md.damping_ratio), md.damping_ratio, np.nan)
    for j in BODY_MODES:
        a.plot(v, zeta[:, j], color=MODE_COLORS[j], lw=0.9, alpha=0.7, label=md.names[j])
    a.plot(v, body_damping(md), color="k", lw=1.8, marker="o", ms=2.5, label="body damping")
    a.axhline(ZETA_REF, color=GREY, ls="--", lw=1.0, label=f"reference ζ = {ZETA_REF:g}")
    a.axhline(0.0, color="k", lw=0.8)
    _mark_unstable(a, v, md.unstable)
    where = _onset_and_ground(a, md, v, v_physical)
    a.set(ylabel="Damping ratio ζ [-]", title=f"Body-mode damping vs speed ({where})")
    reach = max([v[-1], *(to_kph(circuit_span(c)[1]) * (1 + MARGIN_REF) for c in circuits)])
    if reach > v[-1] + 1e-9:  # the margin reaches beyond the analysed speeds
        a.axvspan(v[-1], reach * 1.01, color=GREY, alpha=0.12, lw=0, label="not analysed")
    a.set_xlim(v[0], reach * 1.01)
    a.set_ylim(top=max(ZETA_REF * 1.25, float(np.nanmax(zeta[:, list(BODY_MODES)])) * 1.1))
    a.legend(loc="upper left", ncol=3, fontsize=8)
    if strip is None or not circuits:
        a.set_xlabel(SPEED_LABEL)
        return fig
    _stability_strip(strip, md, circuits, v_physical)
    return fig


def _onset_and_ground(a, md, v, v_physical) -> str:
    """Mark the onset of instability and the speeds on the ground; the title's words."""
    from aeroride.core.stability import onset_speed

    onset = onset_speed(md)
    ground = None if v_physical is None or to_kph(v_physical) >= v[-1] else to_kph(v_physical)
    if onset is not None and ground is not None and to_kph(onset) > ground:
        onset = None  # on the ground: not an instability of the car on its springs
    if onset is not None:
        _mark_speed(a, to_kph(onset), UNSTABLE, f"onset of instability {to_kph(onset):.0f} km/h")
        return f"unstable from {to_kph(onset):.0f} km/h"
    if ground is not None:
        a.axvspan(ground, v[-1], color="#8c6d46", alpha=0.13, lw=0, label="on the ground")
        return f"stable up to the ground contact at {ground:.0f} km/h"
    return f"stable at every analysed speed to {v[-1]:.0f} km/h"


def _stability_strip(strip, md, circuits, v_physical=None) -> None:
    """One bar per circuit over the speeds it is driven at, its S and margin, and a tick at
    the top speed plus the margin the index asks for."""
    from aeroride.core.stability import MARGIN_REF, circuit_span, margin_text, stability_index

    for k, c in enumerate(circuits):
        lo, hi = (to_kph(x) for x in circuit_span(c))
        st = stability_index(md, c, v_physical=v_physical)
        strip.barh(k, hi - lo, left=lo, height=0.72, color="#b9b9b9", gid=c.name)
        strip.plot([hi * (1 + MARGIN_REF)] * 2, [k - 0.36, k + 0.36], color=UNSTABLE, lw=1.4)
        margin = margin_text(st)
        strip.text(
            (lo + hi) / 2,
            k,
            f"S = {st.index:.2f}, margin {margin}",
            ha="center",
            va="center",
            fontsize=8,
        )
    strip.set_yticks(range(len(circuits)), [c.name for c in circuits])
    strip.set_ylim(len(circuits) - 0.5, -0.5)
    strip.grid(axis="y", visible=False)
    strip.set(xlabel=SPEED_LABEL)
    strip.set_title(
        f"Circuit speeds (time-at-speed support); red tick: top speed + {100 * MARGIN_REF:.0f} %",
        fontsize=9,
        loc="left",
    )


# --- all of them ---------------------------------------------------------------------------------

FIGURES = {
    "ride_heights": "Dynamic ride heights, suspension travel and tyre deflection (seed Fig. 5)",
    "aero_coefficients": "Cz, aero balance and Cm vs speed (seed Fig. 6)",
    "downforce": "Downforce vs speed",
    "axle_rates": "Axle stiffness vs speed (seed Fig. 13)",
    "frf_magnitude": "Contact-load FRF magnitude (seed Fig. 7)",
    "contact_load_psd": "Contact-load PSD, the seed's inertance (seed Fig. 9)",
    "contact_load_rms": "Contact-load RMS and circuit windows (seed Fig. 10)",
    "rhpi_bars": "RHPI per circuit (seed Fig. 14)",
    "modes": "Mode frequencies and damping ratios",
    "stability": "Body-mode damping vs speed and the aero-stability index per circuit",
}


def all_figures(res, circuits=None) -> dict[str, Figure]:
    """Every figure of an :class:`~aeroride.AnalysisResult`, by name (``FIGURES``' keys).

    ``circuits`` (default: those of the RHPI) are the windows shown on the RMS figure.
    """
    return {
        name: figure(res, name, circuits)
        for name in FIGURES
        if name != "rhpi_bars" or res.rhpi.circuits
    }


def _damper_curves(res) -> Figure:
    from aeroride.plots.dampers import damper_curves  # it imports this module

    return damper_curves(res)


@_styled
def _rhpi_t(res) -> Figure:
    """The circuits' RHPI_t figure, its bars front, rear and average as in ``rhpi_bars``."""
    from aeroride.plots.circuits import rhpi_t_figure

    fig = rhpi_t_figure(res.rhpi, res.response.road)
    a = fig.axes[0]
    for artist in [*a.patches, *a.texts]:  # the front/rear bars and their labels, redrawn
        artist.remove()
    a.containers.clear()
    _rhpi_t_bars(a, res.rhpi, res.response.road)
    return fig


def _rhpi_t_bars(a, rhpi, common) -> None:
    """RHPI_t [N] per circuit: front, rear and their average, labelled with the circuit's road."""
    from aeroride.plots.circuits import _road

    x = np.arange(len(rhpi.circuits))
    w = 0.27
    tw = np.asarray(rhpi.time_weighted, dtype=float)
    colors = (COLORS["front"], COLORS["rear"], "#555555")
    for j, (col, color) in enumerate(zip(rhpi.COLUMNS, colors, strict=True)):
        bars = a.bar(x + (j - 1) * w, tw[:, j], w, color=color, label=col)
        a.bar_label(bars, fmt="%.0f", fontsize=7, padding=1)
    a.set_xticks(x, [f"{c.name}\nroad {_road(c, common)}" for c in rhpi.circuits])
    top = float(np.nanmax(tw)) if tw.size and np.isfinite(tw).any() else 1.0
    a.set_ylim(0, 1.2 * top)
    a.set(
        ylabel="RHPI$_t$ [N]", title="Time-weighted RHPI on each circuit's road (lower is better)"
    )
    a.grid(axis="x", visible=False)
    a.legend(loc="upper left", ncols=3)


def figure(res, name: str, circuits=None) -> Figure:
    """One figure of an analysis by its name in ``FIGURES`` (``circuits`` as in all_figures)."""
    sw, resp = res.sweep, res.response
    circuits = res.rhpi.circuits if circuits is None else tuple(circuits)
    make = {
        "ride_heights": lambda: ride_heights(sw),
        "aero_coefficients": lambda: aero_coefficients(sw),
        "downforce": lambda: downforce(sw),
        "axle_rates": lambda: axle_rates(sw),
        "frf_magnitude": lambda: frf_magnitude(resp),
        "contact_load_psd": lambda: contact_load_psd(resp),
        "contact_load_rms": lambda: contact_load_rms(resp, circuits),
        "rhpi_bars": lambda: rhpi_bars(res.rhpi),
        "modes": lambda: modes(res.modes),
        "stability": lambda: stability(res.modes, circuits, v_physical=sw.ground_contact_speed),
        "damper_curves": lambda: _damper_curves(res),
        "rhpi_t": lambda: _rhpi_t(res),
    }
    if name not in make:
        raise ValueError(f"unknown figure {name!r}; expected one of {', '.join(make)}")
    return make[name]()
