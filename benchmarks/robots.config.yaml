acrobot_actuated_joints: [shoulder, elbow]
acrobot_effort_limits: [60.0, 30.0]
acrobot_velocity_limits: [3.0, 3.0]
demo_quick: true
