#!/usr/bin/env python3
"""Check a CommonRoad solution file against a scenario, with per-check diagnostics.

Usage:  python tools/commonroad_check.py [--json PATH] SCENARIO.xml SOLUTION.xml

Runs the official validity test
``commonroad_dc.feasibility.solution_checker.valid_solution(scenario, pps, solution)``
(which raises on the first failing check) and additionally runs each of its
sub-checks on its own, so that one failure does not hide the others:

  solved_all_problems  every planning problem of the scenario has a solution
  initial_state        trajectory starts at the planning problem's initial state
                       (solution_checker.starts_at_correct_state: |pos|,|orient|
                       <= 0.1, |v| <= 2.0)
  collision            ego rectangle (vehicle l x w, centred on the state
                       position) vs. the scenario's obstacles, at each time step
  road_boundary        ego rectangle vs. the Triangle-based road-boundary mesh
                       (solution_checker._construct_boundary_checker; needs the
                       `triangle` package)
  ego_collision        ego vehicles vs. each other (multi-problem solutions)
  goal_reached         planning_problem.goal.is_reached() on every state;
                       reports the time steps at which the goal is reached
  feasibility          kinematic feasibility of the trajectory for the vehicle
                       model/type of the benchmark id
                       (feasibility_checker.trajectory_feasibility, or
                       input_vector_feasibility for input-vector solutions);
                       reports the first failing transition

After the checks, the official CommonRoad cost of the solution
(commonroad_dc.costs.evaluation.CostFunctionEvaluator.evaluate_pp_solution,
summed over the planning problems as SolutionResult does) is evaluated for the
cost function of the solution's benchmark id (e.g. WX1) and for SA1, with the
vehicle type that CostFunctionEvaluator.init_from_solution takes (the first
vehicle id's).  Input-vector solutions are evaluated on the trajectory
simulated from the inputs (as the checks above do); evaluate_solution itself
would fail on them for lack of positions.  The cost needs the `commonroad-clcs`
package (the route matcher's curvilinear coordinate systems).

Output: one line ``check NAME: ok|FAILED (details)`` per sub-check, then
``valid_solution: True|False``, then one line per cost function
``cost WX1: TOTAL (T=VALUE*WEIGHT, V=..., ...)`` with each partial cost's
unweighted value and its weight (TOTAL = sum of VALUE*WEIGHT; with several
planning problems the values are summed over them), or
``cost WX1: unavailable (REASON)`` if the evaluation raised.  Values are printed
to full (shortest round-trip) precision.

--json PATH  also writes, for machine reading,
  {"valid": bool, "benchmark_id": str, "valid_solution_error": str|null,
   "checks": {NAME: {"ok": bool, "detail": str}},
   "costs": {"WX1": {"total": float, "partials": {"T": {"value": float,
                                                        "weight": float}, ...},
                     "per_planning_problem": {"1": {"total":..., "partials": {...}}}},
             "SA1": ...}}
  an unavailable cost is {"total": null, "partials": {}, "error": REASON};
  non-finite numbers are written as null.

Exit code: 0 valid, 1 invalid, 2 bad input (unreadable/unparsable file, unknown
planning-problem ids, solution for a different scenario, bad arguments) or the
--json file could not be written.  The cost evaluation never changes the exit
code.

Known to work with Python 3.11, commonroad-io 2024.3,
commonroad-drivability-checker 2025.4.0, commonroad-vehicle-models 3.0.2,
triangle 20250106, scipy 1.17, numpy 2.4.  It uses a few private helpers of
commonroad_dc.feasibility.solution_checker (_construct_boundary_checker,
_create_pp_solution_collision_object, _simulate_trajectory_if_input_vector) so
that it checks exactly what valid_solution checks; they may move in other
versions.
"""
import argparse
import json
import math
import sys
import warnings

import numpy as np


class CheckFailed(Exception):
    """A sub-check failed; the message is the complete detail."""


def _fail_input(msg: str):
    print(f"error: {msg}", file=sys.stderr)
    sys.exit(2)


def _fmt_exc(ex: BaseException) -> str:
    """Exception message plus the chain of causes, on one line."""
    parts = []
    while ex is not None:
        parts.append(f"{type(ex).__name__}: {str(ex).strip()}".replace("\n", " | "))
        ex = ex.__cause__
    return " <- ".join(parts)


def load(scenario_path: str, solution_path: str):
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad.common.solution import CommonRoadSolutionReader

    try:
        scenario, pps = CommonRoadFileReader(scenario_path).open()
    except Exception as ex:
        _fail_input(f"cannot read scenario file '{scenario_path}': {_fmt_exc(ex)}")
    try:
        solution = CommonRoadSolutionReader.open(solution_path)
    except Exception as ex:
        _fail_input(f"cannot read solution file '{solution_path}': {_fmt_exc(ex)}")

    if str(solution.scenario_id) != str(scenario.scenario_id):
        _fail_input(f"solution file '{solution_path}' is for scenario '{solution.scenario_id}', "
                    f"but scenario file '{scenario_path}' is '{scenario.scenario_id}'")
    unknown = set(solution.planning_problem_ids) - set(pps.planning_problem_dict)
    if unknown:
        _fail_input(f"solution file '{solution_path}' refers to planning problem id(s) {sorted(unknown)} "
                    f"that do not exist in scenario file '{scenario_path}' "
                    f"(available: {sorted(pps.planning_problem_dict)})")
    if solution.scenario_id.scenario_version != scenario.scenario_id.scenario_version:
        print(f"note: solution benchmark version {solution.scenario_id.scenario_version} != scenario file "
              f"version {scenario.scenario_id.scenario_version} (not checked by valid_solution)")
    return scenario, pps, solution


def check_collision(checker, scenario, pps, solution) -> str:
    """Collide each ego TimeVariantCollisionObject with `checker` (same as solution_checker);
    on collision, locate the colliding time steps via time slices."""
    import commonroad_dc.feasibility.solution_checker as sc
    problems = []
    for pp_sol in solution.planning_problem_solutions:
        ego = sc._create_pp_solution_collision_object(pps, pp_sol, scenario.dt)
        if checker.collide(ego):
            steps = [t for t in range(ego.time_start_idx(), ego.time_end_idx() + 1)
                     if checker.time_slice(t).collide(ego.obstacle_at_time(t))]
            problems.append(f"planning problem {pp_sol.planning_problem_id}: collides at time steps "
                            f"{_ranges(steps)}")
    if problems:
        raise CheckFailed("; ".join(problems))
    return "no collision"


def _ranges(steps) -> str:
    if not steps:
        return "[?]"
    out, start, prev = [], steps[0], steps[0]
    for s in steps[1:] + [None]:
        if s is not None and s == prev + 1:
            prev = s
            continue
        out.append(f"{start}" if start == prev else f"{start}-{prev}")
        if s is not None:
            start = prev = s
    return "[" + ", ".join(out) + "]"


def check_obstacles(scenario, pps, solution) -> str:
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import create_collision_checker
    return check_collision(create_collision_checker(scenario), scenario, pps, solution)


def check_road_boundary(scenario, pps, solution) -> str:
    import commonroad_dc.feasibility.solution_checker as sc
    return check_collision(sc._construct_boundary_checker(scenario), scenario, pps, solution)


def check_goal(scenario, pps, solution) -> str:
    import commonroad_dc.feasibility.solution_checker as sc
    details, failed = [], False
    for pp_sol in solution.planning_problem_solutions:
        _, traj = sc._simulate_trajectory_if_input_vector(pps, pp_sol, scenario.dt)
        goal = pps.planning_problem_dict[pp_sol.planning_problem_id].goal
        steps = [s.time_step for s in traj.state_list if goal.is_reached(s)]
        if steps:
            details.append(f"pp {pp_sol.planning_problem_id}: reached at time steps {_ranges(steps)}")
        else:
            failed = True
            last = traj.state_list[-1]
            details.append(f"pp {pp_sol.planning_problem_id}: never reached (last state t={last.time_step} "
                           f"pos=({last.position[0]:.3f}, {last.position[1]:.3f}); goal: "
                           + "; ".join(_describe_goal_state(g) for g in goal.state_list) + ")")
    if failed:
        raise CheckFailed("; ".join(details))
    return "; ".join(details)


def _describe_goal_state(g) -> str:
    parts = []
    for attr in ("time_step", "orientation", "velocity"):
        val = getattr(g, attr, None)
        if val is not None:
            parts.append(f"{attr} in [{val.start}, {val.end}]")
    pos = getattr(g, "position", None)
    if pos is not None:
        c = getattr(pos, "center", None)
        parts.append(f"position {type(pos).__name__}" + (f" centre ({c[0]:.2f}, {c[1]:.2f})" if c is not None else ""))
    return ", ".join(parts)


def check_feasibility(scenario, pps, solution) -> str:
    import commonroad_dc.feasibility.feasibility_checker as fc
    from commonroad.common.solution import TrajectoryType
    from commonroad_dc.feasibility.vehicle_dynamics import VehicleDynamics

    dt, details, failed = scenario.dt, [], False
    for pp_sol in solution.planning_problem_solutions:
        pid = pp_sol.planning_problem_id
        vd = VehicleDynamics.from_model(pp_sol.vehicle_model, pp_sol.vehicle_type)
        tag = f"pp {pid} ({pp_sol.vehicle_model.name}/{pp_sol.vehicle_type.name})"
        states = pp_sol.trajectory.state_list
        if pp_sol.trajectory_type in [TrajectoryType.Input, TrajectoryType.PMInput]:
            init = pps.planning_problem_dict[pid].initial_state
            ok, sim = fc.input_vector_feasibility(init, pp_sol.trajectory, vd, dt)
            if ok:
                details.append(f"{tag}: {len(states)} inputs feasible")
            else:
                failed = True
                bad = states[len(sim.state_list) - 1]
                details.append(f"{tag}: input at time step {bad.time_step} violates input bounds "
                               f"{list(vd.input_bounds.lb)}..{list(vd.input_bounds.ub)} or the friction circle: {bad}")
            continue
        ok, inputs = fc.trajectory_feasibility(pp_sol.trajectory, vd, dt)
        if ok:
            details.append(f"{tag}: {len(states) - 1} transitions feasible")
            continue
        failed = True
        k = len(inputs.state_list) - 1          # index of the failing transition k -> k+1
        x0, x1 = states[k], states[k + 1]
        u = vd.input_to_array(inputs.state_list[-1])[0]
        x0v, x1v = vd.state_to_array(x0)[0], vd.state_to_array(x1)[0]
        x1s = vd.forward_simulation(x0v.copy(), u, dt, throw=False)
        msg = (f"{tag}: transition time step {x0.time_step} -> {x1.time_step} infeasible; "
               f"best input steering_angle_speed={u[0]:.4f} rad/s, acceleration={u[1]:.4f} m/s^2")
        if x1s is None:
            msg += " violates input bounds / friction circle"
        else:
            d = np.abs(x1v[:2] - x1s[:2])
            do = fc._angle_diff(x1v[4], x1s[4]) if len(x1v) > 4 else float("nan")
            msg += (f"; |dx|={d[0]:.4f} m, |dy|={d[1]:.4f} m, |dorient|={do:.4f} rad, "
                    f"dv={x1v[3] - x1s[3]:+.4f} m/s (limits: pos < 0.02 m, orient < 0.03 rad)")
        details.append(msg)
    if failed:
        raise CheckFailed("; ".join(details))
    return "; ".join(details)


EXTRA_COST_FUNCTIONS = ("SA1",)


def _num(x) -> str:
    """Full precision: the shortest repr that round-trips the float."""
    return repr(float(x))


def _weight(w) -> str:
    """Weights as in evaluation.cost_function_mapping: 10, 0.1, 100000 (integral ones without '.0')."""
    w = float(w)
    return str(int(w)) if w.is_integer() and abs(w) < 1e15 else repr(w)


def evaluate_cost(scenario, pps, solution, cost_function_name: str) -> dict:
    """Official CommonRoad cost of `solution` for one cost function, as
    {"total", "partials": {name: {"value", "weight"}}, "per_planning_problem"}.
    Raises whatever the evaluation raises (route matcher, partial cost functions)."""
    from commonroad.common.solution import CostFunction
    from commonroad_dc.costs.evaluation import CostFunctionEvaluator
    from commonroad_dc.costs.route_matcher import LaneletRouteMatcher
    import commonroad_dc.feasibility.solution_checker as sc

    try:
        cost_function = CostFunction[cost_function_name]
    except KeyError:
        raise ValueError(f"unknown cost function '{cost_function_name}' "
                         f"(known: {', '.join(c.name for c in CostFunction)})") from None
    # vehicle type exactly as CostFunctionEvaluator.init_from_solution takes it
    vehicle_type = CostFunctionEvaluator.init_from_solution(solution).vehicle_type
    evaluator = CostFunctionEvaluator(cost_function, vehicle_type)
    total, partials, per_pp = 0.0, {}, {}
    try:
        for pp_sol in solution.planning_problem_solutions:
            pid = pp_sol.planning_problem_id
            _, traj = sc._simulate_trajectory_if_input_vector(pps, pp_sol, scenario.dt)
            res = evaluator.evaluate_pp_solution(scenario, pps.planning_problem_dict[pid], traj)
            pp_partials = {}
            for pcf, value in res.partial_costs.items():
                weight = float(res.weights[pcf])
                pp_partials[pcf.name] = {"value": float(value), "weight": weight}
                acc = partials.setdefault(pcf.name, {"value": 0.0, "weight": weight})
                acc["value"] += float(value)
            per_pp[str(pid)] = {"total": float(res.total_costs), "partials": pp_partials}
            total += float(res.total_costs)
    finally:
        # the route matcher caches the scenario's collision checker on the class (lru_cache);
        # drop it so that nanobind does not report leaked instances at exit
        LaneletRouteMatcher.scenario_cc.cache_clear()
    return {"total": total, "partials": partials, "per_planning_problem": per_pp}


def cost_function_names(solution):
    names = []
    for cid in list(solution.cost_ids) + list(EXTRA_COST_FUNCTIONS):
        if cid not in names:
            names.append(cid)
    return names


def report_costs(scenario, pps, solution) -> dict:
    """Evaluate and print every cost function; never raises."""
    costs = {}
    for name in cost_function_names(solution):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                c = evaluate_cost(scenario, pps, solution, name)
            parts = ", ".join(f"{k}={_num(p['value'])}*{_weight(p['weight'])}" for k, p in c["partials"].items())
            print(f"cost {name}: {_num(c['total'])} ({parts})")
        except BaseException as ex:     # incl. SystemExit/assertions from deep inside the evaluator
            if isinstance(ex, KeyboardInterrupt):
                raise
            c = {"total": None, "partials": {}, "error": _fmt_exc(ex) + _where(ex)}
            print(f"cost {name}: unavailable ({c['error']})")
        costs[name] = c
        sys.stdout.flush()
    return costs


def _where(ex: BaseException) -> str:
    """' (at FILE:LINE in FUNCTION)' of the innermost frame of ex's traceback."""
    import os
    import traceback
    frames = traceback.extract_tb(ex.__traceback__)
    if not frames:
        return ""
    f = frames[-1]
    return f" (at {os.path.basename(f.filename)}:{f.lineno} in {f.name})"


def _json_safe(obj):
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (bool, str)) or obj is None:
        return obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return str(obj)


def main(argv) -> int:
    parser = argparse.ArgumentParser(
        prog="commonroad_check.py", description=__doc__.split("\n\n")[0],
        usage=__doc__.split("\n\n")[1].split("Usage:", 1)[1].strip().split(" ", 1)[1])
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    parser.add_argument("scenario")
    parser.add_argument("solution")
    try:
        args = parser.parse_args(argv[1:])
    except SystemExit as ex:
        return 0 if ex.code == 0 else 2
    warnings.filterwarnings("ignore", message="Not a valid scenario ID")
    scenario, pps, solution = load(args.scenario, args.solution)
    import commonroad_dc.feasibility.solution_checker as sc

    checks = [
        ("solved_all_problems", lambda: sc.solved_all_problems(pps, solution) and
         f"planning problems {sorted(solution.planning_problem_ids)}"),
        ("initial_state", lambda: sc.starts_at_correct_state(solution, pps) and "matches planning problem"),
        ("collision", lambda: check_obstacles(scenario, pps, solution)),
        ("road_boundary", lambda: check_road_boundary(scenario, pps, solution)),
        ("ego_collision", lambda: not sc.ego_collision(scenario, pps, solution) and "no collision"),
        ("goal_reached", lambda: check_goal(scenario, pps, solution)),
        ("feasibility", lambda: check_feasibility(scenario, pps, solution)),
    ]
    results = {}
    for name, fn in checks:
        try:
            detail = fn()
            if detail is False or detail is None:      # a check that returned False instead of raising
                raise CheckFailed(f"returned {detail}")
            ok, detail = True, str(detail)
        except Exception as ex:
            ok, detail = False, str(ex) if isinstance(ex, CheckFailed) else _fmt_exc(ex)
        results[name] = {"ok": ok, "detail": detail}
        print(f"check {name}: {'ok' if ok else 'FAILED'} ({detail})")
        sys.stdout.flush()

    valid_error = None
    try:
        valid, _ = sc.valid_solution(scenario, pps, solution)
    except Exception as ex:     # valid_solution raises on the first failed check
        valid = False
        valid_error = _fmt_exc(ex)
        print(f"valid_solution raised: {valid_error}")
    valid = bool(valid)
    print(f"valid_solution: {valid}")
    sys.stdout.flush()

    costs = report_costs(scenario, pps, solution)

    rc = 0 if valid else 1
    if args.json:
        doc = {"valid": valid, "benchmark_id": str(solution.benchmark_id), "valid_solution_error": valid_error,
               "checks": results, "costs": costs}
        try:
            with open(args.json, "w") as f:
                json.dump(_json_safe(doc), f, indent=2, allow_nan=False)
                f.write("\n")
        except OSError as ex:
            print(f"error: cannot write JSON file '{args.json}': {_fmt_exc(ex)}", file=sys.stderr)
            rc = 2
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv))
