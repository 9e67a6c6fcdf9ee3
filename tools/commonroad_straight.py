#!/usr/bin/env python3
"""A negative control for tools/commonroad_check.py: writes a KS solution that
drives straight on from the planning problem's initial state at its initial
speed (zero steering), which on a scenario with an obstacle ahead in the
ego's lane must be rejected for the collision.

Usage:  python tools/commonroad_straight.py SCENARIO.xml SOLUTION.xml [STEPS]
"""
import math
import sys

import numpy as np

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import (CommonRoadSolutionWriter, CostFunction,
                                        PlanningProblemSolution, Solution,
                                        VehicleModel, VehicleType)
from commonroad.scenario.state import KSState
from commonroad.scenario.trajectory import Trajectory


def main() -> int:
    if len(sys.argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 2
    scenario, problems = CommonRoadFileReader(sys.argv[1]).open()
    steps = int(sys.argv[3]) if len(sys.argv) == 4 else 30
    solutions = []
    for pp in problems.planning_problem_dict.values():
        s0 = pp.initial_state
        dt = scenario.dt
        states = [
            KSState(position=np.asarray(s0.position) + k * dt * s0.velocity *
                    np.array([math.cos(s0.orientation), math.sin(s0.orientation)]),
                    steering_angle=0.0, velocity=s0.velocity,
                    orientation=s0.orientation, time_step=s0.time_step + k)
            for k in range(steps + 1)
        ]
        solutions.append(PlanningProblemSolution(
            planning_problem_id=pp.planning_problem_id,
            vehicle_model=VehicleModel.KS, vehicle_type=VehicleType.BMW_320i,
            cost_function=CostFunction.WX1,
            trajectory=Trajectory(states[0].time_step, states)))
    solution = Solution(scenario.scenario_id, solutions)
    CommonRoadSolutionWriter(solution).write_to_file(
        output_path=".", filename=sys.argv[2], overwrite=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
