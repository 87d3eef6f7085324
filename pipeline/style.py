"""The one colour scheme of ppclmp's views: Rerun, the HTML report and the matplotlib plots.

Right leg green, left leg red, as in the paper's Fig. 1b ("the right (green) and left (red) legs").
Each colour is given as 0-255 RGB (Rerun) and as a hex string (matplotlib, HTML); `side_color`
accepts "right"/"left" or the paper's side index i (1 left, 2 right, θ_ij).

Phase colours follow the right leg's gait phases of Fig. 1b/Fig. 2: right swing, double stance with
the right leg in front, right single stance, double stance with the right leg behind. Measured
data are drawn in greys so they never look like a side: the measured mean dark grey, its ± SD band
and Winter's normative band light grey.
"""
from __future__ import annotations

RGB = tuple[int, int, int]

SIDE_RGB: dict[str, RGB] = {"right": (44, 160, 44), "left": (214, 39, 40)}  # matplotlib's tab:green / tab:red
SIDE_INDEX = {1: "left", 2: "right"}  # θ_ij: i = 1 left, 2 right

# The phase a cycle sample is in (model.cycle's phase labels), by colour.
PHASE_RGB: dict[str, RGB] = {
    "left single stance / right swing": (44, 160, 44),      # right swing: the right leg's colour
    "double stance, right in front": (31, 119, 180),        # tab:blue
    "right single stance / left swing": (214, 39, 40),      # left swing: the left leg's colour
    "double stance, left in front": (148, 103, 189),        # tab:purple
}
PHASE_SHORT = {"left single stance / right swing": "right swing", "double stance, right in front": "double stance (right in front)",
               "right single stance / left swing": "left swing", "double stance, left in front": "double stance (left in front)"}
OTHER_PHASE_RGB: RGB = (127, 127, 127)

MEASURED_RGB: RGB = (77, 77, 77)         # a measured signal or mean ("0.3" in matplotlib)
MEASURED_BAND_RGB: RGB = (217, 217, 217)  # measured ± SD, Winter ± SD ("0.85")
RAW_ALPHA = 110                           # raw (unfiltered) signals: the side's colour, translucent
GROUND_RGB: RGB = (120, 120, 120)
KEYPOINT_RGB: RGB = (255, 200, 0)         # measured keypoints (video / motion capture), the same on both sides' markers
RESIDUAL_RGB: RGB = (255, 127, 14)        # tab:orange: measured − model
EVENT_VALID_RGB: RGB = (30, 30, 30)
EVENT_REJECTED_RGB: RGB = (230, 120, 0)
STRIDE_REJECTED_RGB: RGB = (230, 120, 0)


def hex_color(rgb: RGB) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def side_name(side: str | int) -> str:
    if isinstance(side, int):
        return SIDE_INDEX[side]
    s = str(side).split("_")[0]  # "right_shank" → "right"
    if s not in SIDE_RGB:
        raise ValueError(f"unknown side {side!r}: expected 'left', 'right', 1 or 2")
    return s


def side_rgb(side: str | int) -> RGB:
    """0-255 RGB of a side ("right", "left_thigh", 1, 2)."""
    return SIDE_RGB[side_name(side)]


def side_color(side: str | int) -> str:
    """Hex colour of a side for matplotlib / HTML ("right" → "#2ca02c")."""
    return hex_color(side_rgb(side))


def phase_rgb(phase: str) -> RGB:
    return PHASE_RGB.get(phase, OTHER_PHASE_RGB)


MEASURED = hex_color(MEASURED_RGB)
MEASURED_BAND = hex_color(MEASURED_BAND_RGB)
