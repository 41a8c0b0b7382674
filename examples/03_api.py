"""The README's API example: plan an approach, then run one autonomous jump in MuJoCo."""

from planner import Obstacle, plan_approach
from sim.episode import Scenario, run_episode

plan = plan_approach(distance_m=5.0, speed_mps=2.4)  # Sec. IV-B: N* strides, Δv* per stride
print(f"N* = {plan.n_steps}, Δv* = {plan.speed_changes_mps.round(2)} m/s")
result = run_episode(Scenario([Obstacle(distance_m=5.0, height_m=0.33)], speed_mps=2.4))
print(result.outcome, "-", result.reason)
