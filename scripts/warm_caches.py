"""Fill numba's on-disk cache (``NUMBA_CACHE_DIR``) for the package on ``sys.path``: the nodes'
hot paths, the follower's collision-avoidance filter and the offline simulator's kernel, each
for the types the package calls them with. ``scripts/setup.sh`` runs it once per build, for the
source tree and for install/ (numba keys its cache on the file's path), so that no node, run,
``simulate`` or test compiles them (3 to 10 s each, with the GIL held).

    python scripts/warm_caches.py CONFIG_DIR
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional


def main(argv: Optional[List[str]] = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not Path(args[0]).is_dir():
        print('usage: warm_caches.py CONFIG_DIR', file=sys.stderr)
        return 2
    configs = Path(args[0])
    from formation_control.core.hot_path.compiled import compile_all
    compile_all()
    from formation_control.core.config.parser import load_scenario
    from formation_control.core.config.scenario import lookahead_speed
    from formation_control.core.control.controller import TrackingController
    from formation_control.core.control.follower_law import FollowerLaw
    from formation_control.core.control.neighbours import NeighbourPoses
    from formation_control.core.simulation.simulator import simulate
    for name in ('example2_pentagon', 'crossing_safety'):       # without and with the filter
        simulate(load_scenario(configs / f'{name}.yaml'), duration=0.05)
    scenario = load_scenario(configs / 'crossing_safety.yaml')
    robot, ctrl, barrier = scenario.robot, scenario.controller, scenario.barrier
    assert scenario.formation is not None
    # the follower's law compiles its filter and calls it once, as the node builds it
    FollowerLaw(TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v, ctrl.eta_omega,
                                   ctrl.omega_margin, ctrl.sample_time),
                scenario.formation.slots[0], robot, barrier,
                NeighbourPoses(list(scenario.follower_names[1:]),
                               lookahead_speed(robot.v_max, robot.omega_max, barrier.lookahead),
                               10.0 * ctrl.sample_time))
    return 0


if __name__ == '__main__':
    sys.exit(main())
