"""The one episode tracker (checker and analyser)."""
import math

from formation_control.core.episodes import Episode, EpisodeTracker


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
