"""The one episode tracker (checker and analyser)."""
import math

import numpy as np

from formation_control.core.inputs.episodes import (Episode, episodes_of, EpisodeTracker,
                                                    LimitSummary)


def test_episodes_start_grow_and_end():
    track = EpisodeTracker()
    samples = [(False, 1.0), (True, 12.0), (True, 15.0), (True, 13.0), (False, 2.0),
               (True, math.inf), (False, 0.0)]
    changes = [track.sample(holds, 0.01 * k, k, value, float(k), -float(k))
               for k, (holds, value) in enumerate(samples)]
    assert changes == [None, 'start', None, None, 'end', 'start', 'end']
    assert track.episodes == [Episode(0.01, 1, 1.0, -1.0, 15.0, 0.04, 3),
                              Episode(0.05, 5, 5.0, -5.0, math.inf, 0.06, 1)]
    assert not track.active


def test_an_open_episode_has_no_end():
    track = EpisodeTracker()
    track.sample(True, 2.0, 200, 20.0, 0.0, 0.0)
    assert track.active and track.episodes[-1].end is None
    assert track.episodes[-1].to_dict() == {'start': 2.0, 'start_step': 200, 'x': 0.0,
                                            'y': 0.0, 'peak': 20.0, 'end': None, 'steps': 1}


def test_a_whole_series_gives_the_trackers_episodes():
    holds = [False, True, True, False, True, True, True]
    value = [1.0, 12.0, 14.0, 2.0, 13.0, 15.0, 12.5]
    t = 0.01 * np.arange(7)
    x = np.arange(7.0)
    track = EpisodeTracker()
    for k in range(7):
        track.sample(holds[k], t[k], 100 + k, value[k], x[k], -x[k])
    assert episodes_of(t, holds, value, x, -x, first_step=100) == track.episodes
    assert track.episodes[-1].end is None                  # still going at the end


def test_the_shared_summary_block():
    episodes = [Episode(1.5, 150, 0.0, 0.0, 12.0, 1.6, 10)]
    block = LimitSummary(11.5, 12.0, 10, episodes, 3).to_dict()
    assert block == {'omega_max': 11.5, 'max_abs_omega_cmd': 12.0,
                     'omega_violation_steps': 10, 'omega_violation_episodes': 1,
                     'first_omega_violation_time': 1.5, 'violations': [episodes[0].to_dict()],
                     'wheel_saturation_steps': 3}
    # episodes not kept (a simulator history thinned out): the count and first time only
    thin = LimitSummary(11.5, 12.0, 10, None, 3, episode_count=2).to_dict(0.7)
    assert thin['omega_violation_episodes'] == 2 and thin['violations'] is None
    assert thin['first_omega_violation_time'] == 0.7
