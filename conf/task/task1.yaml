# Task I (paper Sec. Simulation Tasks): a 30 m wide pipe with square (90 deg) turns.
# Leader starts at (18, 0), follower at (1, 0), both heading +x; the ending position is (240, 0).
# The centerline starts at x = -60 so extra followers fit behind, and runs 40 m past the goal so that
# the sonar never sees an end cap before the leader finishes. The start end is capped, the goal end open.
name: task1
width: 30.0
centerline: [[-60.0, 0.0], [70.0, 0.0], [70.0, 50.0], [150.0, 50.0], [150.0, 0.0], [280.0, 0.0]]
goal: [240.0, 0.0]
leader_start: {position: [18.0, 0.0], heading_deg: 0.0}
follower_start: {position: [1.0, 0.0], heading_deg: 0.0}
obstacles: []
