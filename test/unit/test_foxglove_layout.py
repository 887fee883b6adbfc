"""foxglove_layout: the panels a formation's runs need, in the nodes' world frame, with the
tools that send the leader a goal."""
import json

from bag_helpers import run_in_process


def test_the_layout_names_the_formation_and_sends_goals(root, tmp_path):
    out = tmp_path / 'layout.json'
    result = run_in_process('foxglove_layout', root / 'config/goals_pentagon.yaml', '--out', out,
                            '--world-frame', 'map')
    assert result.returncode == 0, result.stderr
    layout = json.loads(out.read_text())
    panels = layout['configById']
    scene = panels['3D!formation']
    assert scene['followTf'] == 'map' and scene['layers']['grid']['frameId'] == 'map'
    assert scene['publish'] == {**scene['publish'], 'type': 'pose',
                                'poseTopic': '/formation/goal_pose'}
    goal = panels['Publish!goal']
    assert goal['topicName'] == '/formation/goal_pose'
    assert goal['datatype'] == 'geometry_msgs/msg/PoseStamped'
    assert json.loads(goal['value'])['header']['frame_id'] == 'map'
    assert 'w_max = 11.5 rad/s' in panels['Plot!omega']['title']
    labels = [p['label'] for p in panels['Plot!D']['paths']]
    assert len(labels) == 5 and all('b_D = ' in label for label in labels)
    # every panel the layout places is configured
    placed = json.dumps(layout['layout'])
    assert all(name in placed for name in panels)


def test_a_frame_must_be_named(root):
    result = run_in_process('foxglove_layout', root / 'config/example2_pentagon.yaml',
                            '--world-frame', '/')
    assert result.returncode == 2 and 'must name a frame' in result.stderr
