# Task II (paper Sec. Simulation Tasks): Task I plus rectangular obstacles 20 m long and 5 m wide along
# the walls on both sides of the pipe. The paper's AUVs first meet them after the first turn (Sec.
# Performance, "first met after the first turning"), so the start is Task I's (same sonar readings at step
# 0) and every obstacle lies after the first bend. Each is given by its centre, length (along the pipe),
# width and heading in degrees; each touches one wall and narrows the pipe to 25 m, and they alternate
# sides, never two facing each other: the pipe stays at least 25 m wide everywhere (the two diagonal gaps
# between consecutive obstacles on opposite walls are 15 m along and 20 m across, i.e. exactly 25 m).
name: task2
width: 30.0
centerline: [[-60.0, 0.0], [70.0, 0.0], [70.0, 50.0], [150.0, 50.0], [150.0, 0.0], [280.0, 0.0]]
goal: [240.0, 0.0]
leader_start: {position: [18.0, 0.0], heading_deg: 0.0}
follower_start: {position: [1.0, 0.0], heading_deg: 0.0}
obstacles:
  - {center: [57.5, 35.0], length: 20.0, width: 5.0, heading_deg: 90.0}   # 2nd leg, left wall (x = 55)
  - {center: [100.0, 37.5], length: 20.0, width: 5.0, heading_deg: 0.0}   # 3rd leg, right wall (y = 35)
  - {center: [135.0, 62.5], length: 20.0, width: 5.0, heading_deg: 0.0}   # 3rd leg, left wall (y = 65)
  - {center: [137.5, 15.0], length: 20.0, width: 5.0, heading_deg: 90.0}  # 4th leg, right wall (x = 135)
  - {center: [190.0, 12.5], length: 20.0, width: 5.0, heading_deg: 0.0}   # 5th leg, left wall (y = 15)
  - {center: [225.0, -12.5], length: 20.0, width: 5.0, heading_deg: 0.0}  # 5th leg, right wall (y = -15)
