"""Figures of `edem validate dem`, laid out like those of Chung & Ooi (2011): edem's points
(markers) against the references (lines), one figure per test."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edem_cli.validation.common import new_figure, panel_label, save_figure

MARKERS = ("o", "s", "^", "D")


def _by_material(points: list[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for p in points:
        groups.setdefault(p["material"], []).append(p)
    return groups


def normal_impact(out: Path, test: int, points: list[dict]) -> str:
    """(a) normal force against time, (b) against overlap: edem and Hertz theory."""
    fig, (force, law) = new_figure(2)
    histories = [p for p in points if p["quantity"] == "force_history"]
    for k, p in enumerate(histories):
        s = p["series"]
        t, f, d = 1e6 * s["t_s"], 1e-3 * s["force_N"], 1e6 * s["overlap_m"]
        force.plot(t, 1e-3 * s["reference_force_N"], "-", color=f"C{k}", lw=1.2,
                   label=f"{p['material']}, Hertz theory")  # fmt: skip
        force.plot(
            t, f, MARKERS[k], color=f"C{k}", ms=3.5, mfc="none", label=f"{p['material']}, edem"
        )
        inside = d > 0.0
        law.plot(d[inside], f[inside], MARKERS[k], color=f"C{k}", ms=3.5, mfc="none",
                 label=f"{p['material']}, edem")  # fmt: skip
        overlap = np.linspace(0.0, d.max(), 200)
        law.plot(overlap, 1e-3 * p["hertz_stiffness"] * (1e-6 * overlap) ** 1.5, "-",
                 color=f"C{k}", lw=1.0,
                 label=f"{p['material']}, (4/3) E* sqrt(R*) delta^1.5")  # fmt: skip
    force.set_xlabel("time from first touch (us)")
    force.set_ylabel("normal force (kN)")
    law.set_xlabel("overlap (um)")
    law.set_ylabel("normal force (kN)")
    for ax in (force, law):
        ax.legend(fontsize=7)
    what = "two equal spheres" if test == 1 else "sphere on a rigid plane"
    panel_label(force, f"(a) test {test}: elastic normal impact, {what}")
    panel_label(law, "(b) force against overlap")
    return save_figure(fig, out / f"dem_test{test}.png")


def restitution(out: Path, points: list[dict]) -> str:
    fig, (ax,) = new_figure(1)
    ax.plot([0.0, 1.0], [0.0, 1.0], "-", color="0.4", lw=1.0, label="configured")
    for k, (name, group) in enumerate(_by_material(points).items()):
        ax.plot([p["configured"] for p in group], [p["computed"] for p in group], MARKERS[k],
                mfc="none", label=f"{name}, edem")  # fmt: skip
    ax.set_xlabel("configured coefficient of restitution")
    ax.set_ylabel("realised v_n' / v_n")
    ax.legend(fontsize=8)
    panel_label(ax, "test 3: normal impacts at different restitution")
    return save_figure(fig, out / "dem_test3.png")


def _curves(ax, points, x_key, y_key, references, scale=1.0):
    """edem's points and the reference lines of each material on one axis."""
    styles = {"coulomb": ("-", "Coulomb theory"), "microslip": (":", "microslip theory")}
    for k, (name, group) in enumerate(_by_material(points).items()):
        x = [p[x_key] for p in group]
        for ref in references:
            style, label = styles[ref]
            ax.plot(x, [scale * p[f"{y_key}_{ref}"] for p in group], style, color=f"C{k}", lw=1.0,
                    label=f"{name}, {label}")  # fmt: skip
        ax.plot(x, [scale * p[f"{y_key}_computed"] for p in group], MARKERS[k], color=f"C{k}",
                mfc="none", ms=4.5, label=f"{name}, edem")  # fmt: skip
    ax.legend(fontsize=7)


def incident_angle(out: Path, points: list[dict]) -> str:
    """Test 4: tangential restitution, rebound spin and rebound angle against the angle."""
    fig, axes = new_figure(3, width=4.6)
    both = ("coulomb", "microslip")
    _curves(axes[0], points, "angle_deg", "e_t", both)
    _curves(axes[1], points, "angle_deg", "omega", both)
    _curves(axes[2], points, "angle_deg", "rebound_angle_deg", both)
    for ax, label in zip(axes, ("tangential restitution v_t'/v_t", "rebound spin omega_y' (rad/s)",
                                "rebound angle of the contact patch (deg)")):  # fmt: skip
        ax.set_xlabel("incident angle from the normal (deg)")
        ax.set_ylabel(label)
    panel_label(axes[0], "(a) test 4: oblique impacts, |v| = 3.9 m/s")
    panel_label(axes[1], "(b)")
    panel_label(axes[2], "(c)")
    return save_figure(fig, out / "dem_test4.png")


def tangential_speed(out: Path, points: list[dict]) -> str:
    """Test 5: normalised recoil and spin against the normalised incidence."""
    fig, axes = new_figure(2)
    both = ("coulomb", "microslip")
    _curves(axes[0], points, "incidence", "recoil", both)
    _curves(axes[1], points, "incidence", "spin", both)
    axes[0].set_ylabel("normalised recoil v_ct' / (mu v_n)")
    axes[1].set_ylabel("normalised spin R omega_y' / (mu v_n)")
    for ax in axes:
        ax.set_xlabel("normalised incidence v_ct / (mu v_n)")
        ax.axhline(0.0, color="0.85", lw=0.8, zorder=0)
    panel_label(axes[0], "(a) test 5: constant v_n, different v_t")
    panel_label(axes[1], "(b)")
    return save_figure(fig, out / "dem_test5.png")


def spin(out: Path, test: int, points: list[dict]) -> str:
    """Tests 6, 7 and 8: rebound tangential velocity and spin against the initial spin."""
    fig, axes = new_figure(2)
    if test == 7:
        groups = [(f"{p['material']} ({p['sense']}-rotating)", p) for p in points]
        points = [dict(p, material=name) for name, p in groups]
    _curves(axes[0], points, "omega_rad_s", "v_t", ("coulomb",))
    _curves(axes[1], points, "omega_rad_s", "omega", ("coulomb",), scale=-1.0)
    axes[0].set_ylabel("rebound tangential velocity v_x' (m/s)")
    axes[1].set_ylabel("rebound spin -omega_y' (rad/s)")
    for ax in axes:
        ax.set_xlabel("initial spin omega (rad/s)")
    where = {6: "a rigid plane", 7: "an equal free sphere", 8: "a fixed sphere 5 times larger"}
    panel_label(axes[0], f"(a) test {test}: spinning sphere on {where[test]}")
    panel_label(axes[1], "(b)")
    return save_figure(fig, out / f"dem_test{test}.png")
