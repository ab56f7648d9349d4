"""Plan a collision-free motion around a box, then check it again, independently and continuously.

Run: python examples/plan_around_a_box.py
"""

import numpy as np

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.planning import plan_path

arm = Arm.default()
scene = Scene.paper()  # the paper's table, conveyor and discharge station
scene.add_box("crate", (0.06, 0.06, 0.5), (0.0, 0.12, 0.25))  # sizes (m), centre (m): across the way
checker = CollisionChecker(arm, scene)

q0, qf = np.radians([30, 90, 0, 0, 90]), np.radians([150, 90, 0, 0, 90])
straight = checker.check_motion(np.stack([q0, qf]))  # a straight joint-space line
print("the straight move:", straight)
assert not straight.success, "the crate stands across the straight move"

result = plan_path(arm, q0, qf, checker, seed=1)
print(
    f"plan_path: {result.status.value} by {result.planner}, {len(result.path)} waypoints, "
    f"{result.trajectory.duration:.2f} s of motion, planned in {result.planning_time * 1e3:.1f} ms"
)
print("final check:", result.report)
assert result.success and result.report.success

# sample the timed motion at 1 kHz and check every configuration once more
t = np.arange(0.0, result.trajectory.duration, 1e-3)
Q = result.trajectory.sample(t)[1]
assert not np.any(checker.in_collision(Q)), "a sample of the planned motion collides"
print(f"{len(t)} samples at 1 kHz: none collides")
