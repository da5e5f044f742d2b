# Task III (paper Sec. Simulation Tasks): Task I's start, walls at other angles (bends of 45, 45, 59 and
# 59 deg: the leg from (170, 50) to (200, 0) runs at atan(50 / 30) = 59.04 deg), and a pipe 300 m long:
# the ending position is (300, 0). Runs 40 m past the goal, start end capped.
name: task3
width: 30.0
centerline: [[-60.0, 0.0], [60.0, 0.0], [110.0, 50.0], [170.0, 50.0], [200.0, 0.0], [340.0, 0.0]]
goal: [300.0, 0.0]
leader_start: {position: [18.0, 0.0], heading_deg: 0.0}
follower_start: {position: [1.0, 0.0], heading_deg: 0.0}
obstacles: []
