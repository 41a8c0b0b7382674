"""The README's API example: plan an approach and a jump, then run one autonomous jump in MuJoCo."""

from planner import Obstacle, plan_running_jump
from sim.episode import Scenario, run_episode

plan = plan_running_jump(distance_m=5.0, height_m=0.33, speed_mps=2.4)  # the robot's presets
print(plan.status, "-", plan.reason)  # N* approach strides, then the jump (or why not)
dv, flight = plan.approach.plan.speed_changes_mps, plan.jump.flight_time_s
print(f"Δv* = {dv.round(2)} m/s, flight {flight:.2f} s")
result = run_episode(Scenario([Obstacle(distance_m=5.0, height_m=0.33)], speed_mps=2.4))
print(result.outcome, "-", result.reason)
