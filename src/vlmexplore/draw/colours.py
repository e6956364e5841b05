"""The one colour scheme of every map picture: the prompt's map, ``map.png`` and the report's path figures.

Colours are RGB tuples of 0..255 (OpenCV drawing in RGB order); :func:`mpl` gives matplotlib's
0..1 floats. The marks follow the paper's Figure 3 (blue path, green scan points, red robot with an
orange heading arrow, yellow frontiers, magenta numbers); the coverage shades follow its final-path
figures (explored light grey, unexplored dark grey, walls and the outside white).
"""

from __future__ import annotations

RGB = tuple[int, int, int]

# Marks.
TRAJECTORY: RGB = (0, 0, 255)  # blue
SCAN_POINT: RGB = (0, 180, 0)  # green
ROBOT: RGB = (230, 0, 0)  # red dot
HEADING: RGB = (255, 140, 0)  # orange arrow
FRONTIER: RGB = (255, 220, 0)  # yellow contour points
CANDIDATE: RGB = (255, 0, 255)  # magenta numbers
LABEL_OUTLINE: RGB = (0, 0, 0)
DECISION_POINT: RGB = (0, 170, 200)  # cyan ring
BLACKLIST: RGB = (140, 0, 0)  # dark red cross (map.png: a goal not reached)
REACHED: RGB = (0, 110, 40)  # map.png: a blacklisted goal that was reached, a small dark green ring
DROPPED: RGB = (120, 120, 130)  # map.png: a goal blacklisted without a drive (all candidates dropped)
GOAL: RGB = CANDIDATE  # magenta ring
SCALE_BAR: RGB = (255, 0, 0)  # red
TEXT: RGB = (0, 0, 0)
PANEL: RGB = (255, 255, 255)  # footer and legend background
CHOSEN: RGB = (230, 0, 0)  # the red border of the chosen frontier image (paper Figure 4(e))

# The robot's occupancy map (grey levels of the paper's code).
GREY_UNKNOWN = 127
GREY_OCCUPIED = 0
GREY_FREE = 255
UNKNOWN: RGB = (GREY_UNKNOWN, GREY_UNKNOWN, GREY_UNKNOWN)
OCCUPIED: RGB = (GREY_OCCUPIED, GREY_OCCUPIED, GREY_OCCUPIED)
FREE: RGB = (GREY_FREE, GREY_FREE, GREY_FREE)

# Ground-truth coverage (the report's final-path figures).
EXPLORED: RGB = (212, 212, 212)  # navigable and seen
UNEXPLORED: RGB = (97, 97, 97)  # navigable, never seen
BLANK: RGB = (255, 255, 255)  # walls, untraversable, out of bounds


def mpl(rgb: RGB) -> tuple[float, float, float]:
    """The colour as matplotlib's 0..1 floats."""
    return (rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0)
