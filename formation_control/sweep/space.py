"""The sampled space of a sweep: ``--vary NAME=LO..HI`` ranges and the samples drawn in them.

Sample ``i`` of seed ``S`` is drawn from its own generator, ``numpy.random.default_rng([S, i])``:
its values depend on the seed and its index only, not on how many samples the sweep has, how
they are batched or which worker draws them. A sample's numbers are, in order: one uniform value
in [LO, HI) per range (in the order the ranges were given), then, with random initial poses,
three per follower (radius fraction, bearing, heading).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from formation_control.core.config.parser import SCHEMA_BY_NAME, unknown_key_error
from formation_control.core.config.errors import ParameterError

#: Scenario parameters a sweep may not vary: the horizon is ``--duration``.
NOT_VARIED = {'duration': 'give the horizon with --duration'}


@dataclass(frozen=True)
class VaryRange:
    """One varied scenario parameter: its dotted name and the interval [low, high] it is
    drawn from (uniformly; ``low == high`` holds it fixed)."""

    name: str
    low: float
    high: float

    def draw(self, unit: float) -> float:
        """The value at ``unit`` in [0, 1) of the interval."""
        return self.low if self.low == self.high else self.low + (self.high - self.low) * unit


def parse_vary(text: str) -> VaryRange:
    """``NAME=LO..HI`` of a numeric scenario parameter (``controller.eta_v=1.0..12.0``); raises
    :class:`ParameterError` naming what is wrong."""
    name, sep, interval = text.partition('=')
    name = name.strip()
    if not sep or not name:
        raise ParameterError('--vary', text, 'must be NAME=LO..HI (e.g. controller.eta_v=1..12)')
    if name in NOT_VARIED:
        raise ParameterError('--vary', text, NOT_VARIED[name])
    spec = SCHEMA_BY_NAME.get(name)
    if spec is None:
        raise unknown_key_error(name, interval)
    if spec.kind != 'double':
        raise ParameterError('--vary', text, f'{name} is a {spec.kind.replace("_", " ")}: '
                             'only a number can be varied')
    low_text, dots, high_text = interval.partition('..')
    if not dots:
        raise ParameterError('--vary', text, 'the range must be LO..HI')
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise ParameterError('--vary', text, 'LO and HI must be numbers') from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ParameterError('--vary', text, 'LO and HI must be finite')
    if low > high:
        raise ParameterError('--vary', text, f'LO = {low:g} is above HI = {high:g}')
    return VaryRange(name, low, high)


def check_ranges(ranges: Sequence[VaryRange]) -> None:
    """No parameter varied twice."""
    seen = set()
    for r in ranges:
        if r.name in seen:
            raise ParameterError('--vary', r.name, 'is given twice')
        seen.add(r.name)


@dataclass(frozen=True)
class Sample:
    """One scenario of a sweep: its index, the varied values (in the order of the ranges) and,
    with random initial poses, per follower (radius fraction in [0, 1), bearing [rad], heading
    [rad]) of its start relative to its slot at t = 0."""

    index: int
    values: Tuple[float, ...]
    pose_draws: Optional[Tuple[Tuple[float, float, float], ...]] = None


def draw_sample(ranges: Sequence[VaryRange], seed: int, index: int,
                followers: int, random_poses: bool) -> Sample:
    """Sample ``index`` of ``seed`` (see the module docstring for the order of the draws)."""
    rng = np.random.default_rng([seed, index])
    values = tuple(r.draw(float(u)) for r, u in zip(ranges, rng.random(len(ranges))))
    if not random_poses or followers == 0:
        return Sample(index, values)
    draws = rng.random((followers, 3))
    poses = tuple((float(f), 2.0 * math.pi * float(b), math.pi * (2.0 * float(h) - 1.0))
                  for f, b, h in draws)
    return Sample(index, values, poses)


def draw_samples(ranges: Sequence[VaryRange], count: int, seed: int, followers: int,
                 random_poses: bool) -> List[Sample]:
    """Samples 0 .. count - 1 of ``seed``."""
    return [draw_sample(ranges, seed, i, followers, random_poses) for i in range(count)]


def start_offset(draw: Tuple[float, float, float], radius: float) -> Tuple[float, float, float]:
    """(dx [m], dy [m], heading [rad]) of a start drawn uniformly in the disc of ``radius``
    [m] around a slot: sqrt of the radius fraction makes the density uniform over the area."""
    fraction, bearing, heading = draw
    distance = radius * math.sqrt(fraction)
    return distance * math.cos(bearing), distance * math.sin(bearing), heading
