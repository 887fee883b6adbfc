"""``foxglove_layout CONFIG [--out FILE] [--world-frame FRAME]``: a Foxglove layout for a
formation's runs.

Writes a layout (JSON; Foxglove: Layouts -> Import from file) made for the formation of CONFIG:
a 3D panel in the ``world`` frame with TF, ``/formation/markers``, the reference path and every
robot's path (its pose tool sends the leader a goal on /formation/goal_pose); a plot of every
follower's commanded omega with the y axis at +-1.1 w_max and a title naming w_max; a plot of
every follower's formation error D (``/<robot>/formation_error``, ``vector.z``) with each
robot's ultimate bound b_D of (21) in the series name; the ``/diagnostics`` summary; a Publish
panel with a goal to edit and send. Open a bag with Foxglove (Open local file: the
``bag_0.mcap`` of a run), then import the layout; a live run through ``foxglove_bridge`` uses
the same layout.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

from formation_control.core.options.shared_options import WORLD_FRAME as WORLD_FRAME_OPTION
from formation_control.cli.common import check_out_file, fail, load_or_exit
from formation_control.core.reference.feasibility import check_scenario
from formation_control.core.config.scenario import Scenario
from formation_control.core.topics import (DIAGNOSTICS_TOPIC, GOAL_POSE_TOPIC, MARKERS_TOPIC,
                                           REFERENCE_PATH_TOPIC)


#: Where the leader takes goals (formation_control.nodes.plumbing.graph, without ROS).
#: The frame the 3D panel follows unless told: the nodes' default world_frame.
WORLD_FRAME: str = WORLD_FRAME_OPTION.default


def _scene_panel(topics: Dict[str, Any], world: str) -> Dict[str, Any]:
    """The 3D panel: the world frame from above, the grid, and ``topics`` shown."""
    return {
        'followTf': world,
        'followMode': 'follow-none',
        'cameraState': {'perspective': False, 'distance': 40.0, 'phi': 0.0,
                        'thetaOffset': 0.0, 'target': [0, 0, 0],
                        'targetOffset': [0, 0, 0], 'targetOrientation': [0, 0, 0, 1],
                        'fovy': 45, 'near': 0.1, 'far': 5000},
        'scene': {'transforms': {'showLabel': False, 'axisScale': 0.3}},
        'transforms': {},
        'topics': topics,
        'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True,
                            'frameId': world, 'size': 40, 'divisions': 40,
                            'lineWidth': 0.5, 'color': '#248eff33'}},
        # the panel's pose tool sends a goal to the leader (trajectory.type goals)
        'publish': {'type': 'pose', 'poseTopic': GOAL_POSE_TOPIC,
                    'pointTopic': '/clicked_point', 'poseEstimateTopic': '/initialpose',
                    'poseEstimateXDeviation': 0.5, 'poseEstimateYDeviation': 0.5,
                    'poseEstimateThetaDeviation': 0.26179939},
    }


def _goal_panel(world: str) -> Dict[str, Any]:
    """A Publish panel with a goal for the leader in ``world`` (edit x, y and send)."""
    template = {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': world},
                'pose': {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                         'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}}
    return {'topicName': GOAL_POSE_TOPIC, 'datatype': 'geometry_msgs/msg/PoseStamped',
            'buttonText': 'Send goal', 'buttonTooltip': 'the formation goes there '
            '(trajectory.type goals)', 'buttonColor': '#2e7d32', 'advancedView': True,
            'value': json.dumps(template, indent=2)}


def layout(scenario: Scenario, world: str = WORLD_FRAME) -> Dict[str, Any]:
    """The layout document for ``scenario`` (followers, w_max, b_D), the 3D panel in the
    frame ``world`` (the nodes' ``world_frame``)."""
    followers = list(scenario.follower_names)
    w_max = scenario.robot.omega_max
    bounds = check_scenario(scenario).bounds
    topics: Dict[str, Any] = {MARKERS_TOPIC: {'visible': True},
                              REFERENCE_PATH_TOPIC: {'visible': True, 'lineWidth': 0.03,
                                                     'gradient': ['#7f7f7fff', '#7f7f7fff']}}
    for name in followers:
        topics[f'/{name}/path'] = {'visible': True, 'lineWidth': 0.02}
    omega: List[Dict[str, Any]] = [
        {'value': f'/{name}/cmd_vel.twist.angular.z', 'enabled': True, 'label': name,
         'timestampMethod': 'headerStamp'} for name in followers]
    distance: List[Dict[str, Any]] = []
    for name in followers:
        b_d = bounds[name].b_D if name in bounds else None
        label = f'{name} (b_D = {b_d:.3g} m)' if b_d is not None else name
        distance.append({'value': f'/{name}/formation_error.vector.z', 'enabled': True,
                         'label': label, 'timestampMethod': 'headerStamp'})
    return {
        'configById': {
            '3D!formation': _scene_panel(topics, world),
            'Plot!omega': {
                'title': f'omega_cmd [rad/s] (w_max = {w_max:g} rad/s)',
                'paths': omega, 'showLegend': True, 'legendDisplay': 'floating',
                'minYValue': -1.1 * w_max, 'maxYValue': 1.1 * w_max,
                'xAxisVal': 'timestamp', 'showXAxisLabels': True, 'showYAxisLabels': True,
            },
            'Plot!D': {
                'title': 'formation error D [m] of (36) against b_D of (21)',
                'paths': distance, 'showLegend': True, 'legendDisplay': 'floating',
                'minYValue': 0.0, 'xAxisVal': 'timestamp', 'showXAxisLabels': True,
                'showYAxisLabels': True,
            },
            'DiagnosticSummary!diagnostics': {'topicToRender': DIAGNOSTICS_TOPIC,
                                              'pinnedIds': [], 'hardwareIdFilter': '',
                                              'sortByLevel': True},
            'Publish!goal': _goal_panel(world),
        },
        'globalVariables': {},
        'userNodes': {},
        'playbackConfig': {'speed': 1.0},
        'layout': {
            'direction': 'row', 'splitPercentage': 55, 'first': '3D!formation',
            'second': {'direction': 'column', 'splitPercentage': 70,
                       'first': {'direction': 'column', 'first': 'Plot!omega',
                                 'second': 'Plot!D'},
                       'second': {'direction': 'row', 'first': 'DiagnosticSummary!diagnostics',
                                  'second': 'Publish!goal'}},
        },
    }


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='foxglove_layout',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('config', help='ROS 2 params file (config/*.yaml)')
    parser.add_argument('--out', help='layout file to write (default: standard output)')
    parser.add_argument('--world-frame', default=WORLD_FRAME, metavar='FRAME',
                        help="the nodes' world_frame, the 3D panel's fixed frame (default "
                        f'{WORLD_FRAME}; map on localised robots)')
    args = parser.parse_args(argv)
    if not args.world_frame.strip('/'):
        parser.error('--world-frame: must name a frame (e.g. world, map)')
    if args.out:
        check_out_file('foxglove_layout', Path(args.out))       # before any work
    scenario = load_or_exit('foxglove_layout', args.config)
    if not scenario.follower_names:
        fail('foxglove_layout', f'{args.config}: the config has no followers')
    text = json.dumps(layout(scenario, args.world_frame.strip('/')), indent=2) + '\n'
    if args.out:
        try:
            Path(args.out).write_text(text)
        except OSError as exc:
            fail('foxglove_layout', f'cannot write {args.out}: {exc.strerror}', 1)
        print(f'foxglove_layout: wrote {args.out} ({len(scenario.follower_names)} followers)')
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
