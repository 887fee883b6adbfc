"""One colour per robot, the same in every figure of ``analyze`` and in the live markers.

Followers take matplotlib's tab10 colours (without its grey) in config order; the virtual
leader is dark grey and never takes a follower's colour. Pure: no matplotlib, no rclpy.
"""
from __future__ import annotations

from typing import Dict, Sequence, Tuple

RGB = Tuple[float, float, float]

#: tab10 without its grey, in its own order: follower i of the config gets PALETTE[i % 9].
PALETTE: Tuple[RGB, ...] = (
    (0.122, 0.467, 0.706), (1.0, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812))
#: The virtual leader's colour (also its path and the formation polygon's centre mark).
LEADER_COLOUR: RGB = (0.25, 0.25, 0.25)
#: The name the bag reader gives the virtual leader's track.
LEADER_NAME = 'leader'


def follower_colour(index: int) -> RGB:
    """The colour of the ``index``-th follower (0-based, config order)."""
    return PALETTE[index % len(PALETTE)]


def robot_colours(followers: Sequence[str]) -> Dict[str, RGB]:
    """``{name: colour}`` for the leader and each follower in ``followers`` (config order)."""
    colours = {LEADER_NAME: LEADER_COLOUR}
    colours.update({name: follower_colour(i) for i, name in enumerate(followers)})
    return colours
