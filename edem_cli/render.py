"""`edem render RUN`: a picture of the particles of one frame as shaded ellipsoids, without a
viewer: ray cast (kernels/raycast.py) with an orthographic camera that frames the whole
system, Lambert shading under one light, coloured by a chosen attribute, saved as PNG with
matplotlib's headless backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from edem_cli.errors import CaseError
from edem_cli.io.atomic import write_atomically

VIEWS = {
    "iso": ((0.55, 1.0, -0.6), (0.0, 0.0, 1.0)),
    "front": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "side": ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
}
"""Camera: the direction the camera looks along, and the world direction shown up. front
looks along +y (x to the right, z up), side along -x, top down -z (x right, y up)."""
COLOURS = {
    "speed": ("speed (m/s)", lambda f, t: np.linalg.norm(f["frames/velocity"][t], axis=1)),
    "height": ("z (m)", lambda f, t: f["frames/position"][t][:, 2]),
    "charge": ("charge (C)", lambda f, t: f["particles/charge"][()]),
    "material": ("material", lambda f, t: f["particles/material"][()].astype(float)),
    "contact_force": (
        "contact force (N)",
        lambda f, t: np.linalg.norm(f["frames/force_contact"][t], axis=1),
    ),
    "angular_speed": (
        "angular speed (rad/s)",
        lambda f, t: np.linalg.norm(f["frames/angular_velocity"][t], axis=1),
    ),
}
"""Attributes to colour by: their label and how to read them at frame t."""
AMBIENT = 0.3
"""Share of the light that falls on every surface (the rest is Lambert, from the light)."""


def _unit(vector) -> np.ndarray:
    vector = np.asarray(vector, float)
    return vector / np.linalg.norm(vector)


def camera(view: str):
    """Unit direction, right and up vectors of a named view."""
    direction, world_up = (_unit(v) for v in VIEWS[view])
    right = _unit(np.cross(direction, world_up))
    return direction, right, np.cross(right, direction)


def shade(index, normal, values, direction, right, up, colour_map, limits) -> np.ndarray:
    """RGB image (H, W, 3): each hit pixel its particle's colour, dimmed by the angle to a
    light above, left of and behind the camera; white elsewhere."""
    light = _unit(-direction + 0.6 * up - 0.4 * right)
    lambert = np.clip(normal @ light, 0.0, None)
    brightness = AMBIENT + (1.0 - AMBIENT) * lambert
    low, high = limits
    scaled = (values - low) / (high - low) if high > low else np.full_like(values, 0.5)
    colours = colour_map(scaled)[:, :3]
    image = np.ones((*index.shape, 3))
    hit = index >= 0
    image[hit] = colours[index[hit]] * brightness[hit, None]
    return image


def render_run(
    path: Path,
    frame: int = -1,
    colour_by: str = "speed",
    view: str = "iso",
    out: Path | None = None,
    pixels: int = 800,
) -> Path:
    """Write the PNG of frame `frame` (negative: from the end) of the run at `path`; returns
    its path (default: render_<frame>.png in the run folder). CaseError on bad arguments."""
    from edem_cli.io.trajectory import open_for_reading, readable_frames
    from edem_cli.kernels.raycast import cast
    from edem_cli.run_export import trajectory_of

    for name, value, allowed in (("--color-by", colour_by, COLOURS), ("--view", view, VIEWS)):
        if value not in allowed:
            raise CaseError(
                f"{name} {value!r} is not known; the allowed values are {', '.join(allowed)}"
            )
    trajectory = trajectory_of(path)
    try:
        file = open_for_reading(trajectory)
    except OSError as exc:
        raise CaseError(f"{str(trajectory)!r} cannot be read as HDF5: {exc}") from None
    with file:
        frames = readable_frames(file)
        if not -frames <= frame < frames:
            raise CaseError(
                f"--frame {frame} is out of range: the run has {frames} complete frames "
                f"(0 to {frames - 1}, or -1 for the last)"
            )
        t = frame % frames
        centres = file["frames/position"][t]
        quaternions = file["frames/quaternion"][t]
        semi_axes = file["particles/semi_axes"][()]
        label, read = COLOURS[colour_by]
        values = np.asarray(read(file, t), float)
        time = float(file["frames/time"][t])
        step = int(file["frames/step"][t])
    direction, right, up = camera(view)
    reach = semi_axes.max(axis=1)
    across = np.stack([centres @ right, centres @ up], axis=1)
    low = (across - reach[:, None]).min(axis=0)
    high = (across + reach[:, None]).max(axis=0)
    margin = 0.05 * (high - low).max()
    low, high = low - margin, high + margin
    pixel = (high - low).max() / pixels
    width, height = (np.ceil((high - low) / pixel).astype(int) + 1).tolist()
    behind = (centres @ direction).min() - 2.0 * reach.max()
    origin = low[0] * right + low[1] * up + behind * direction
    _, index, normal = cast(
        np.ascontiguousarray(centres), np.ascontiguousarray(quaternions), semi_axes,
        origin, right, up, direction, pixel, width, height,
    )  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import colormaps, pyplot
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    limits = (float(values.min()), float(values.max())) if len(values) else (0.0, 1.0)
    colour_map = colormaps["viridis"]
    image = shade(index, normal, values, direction, right, up, colour_map, limits)
    figure, axis = pyplot.subplots(figsize=(7, 7 * height / width + 0.6))
    axis.imshow(image, origin="lower", interpolation="nearest")
    axis.set_axis_off()
    axis.set_title(f"{trajectory.parent.name}: frame {t}, step {step}, t = {time:.4g} s")
    mappable = ScalarMappable(Normalize(*limits), colour_map)
    figure.colorbar(mappable, ax=axis, label=label, shrink=0.7)
    out = out if out is not None else trajectory.parent / f"render_{t}.png"
    if out.is_dir():
        out = out / f"render_{t}.png"
    write_atomically(out, lambda temporary: figure.savefig(temporary, dpi=pixels / 7,
                                                           format="png"))  # fmt: skip
    pyplot.close(figure)
    return out
