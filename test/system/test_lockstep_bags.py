"""Two lockstep runs of one config record the same bag: every topic's distinct (log time, CDR
bytes) pairs, /rosout and /diagnostics aside (their wall-clock stamps differ)."""
import subprocess

import pytest
import yaml

from bag_helpers import topic_pairs
from conftest import EX2, SCRIPT

pytestmark = pytest.mark.untimed   # lockstep: results independent of timing

#: Example 2's followers near their slots, headings that make the paper's law exceed w_max
#: from t = 0.84 s: the markers then draw violations too.
NEAR_SLOT_STARTS = [9.939, 2.287, 0.933, 8.032, 0.861, -3.132, 8.735, -1.335, -1.169,
                    10.931, -1.763, -0.18, 12.162, 0.667, 1.3]
ASIDE = ('/rosout', '/diagnostics')


def test_two_lockstep_runs_record_the_same_messages_on_every_topic(domain_env, tmp_path):
    document = yaml.safe_load(EX2.read_text())
    document['/**']['ros__parameters']['formation']['initial_poses'] = NEAR_SLOT_STARTS
    config = tmp_path / 'near_slots.yaml'
    config.write_text(yaml.safe_dump(document))
    runs = [subprocess.Popen([str(SCRIPT), str(config), '--lockstep', '--duration', '3',
                              '--no-analyze', '--out', str(tmp_path / f'run{i}')],
                             env=domain_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for i in (1, 2)]
    for proc in runs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, out + err
        assert 'w_max exceeded by' in out.splitlines()[-1]         # violations were drawn
    first, second = (topic_pairs(tmp_path / f'run{i}' / 'bag') for i in (1, 2))
    assert set(first) == set(second)
    assert '/formation/markers' in first and '/robot1/formation_error' in first
    differ = {topic: len(first[topic] ^ second[topic]) for topic in first
              if topic not in ASIDE and first[topic] != second[topic]}
    assert not differ, differ
    assert len(first['/formation/markers']) >= 30
