# Task II (paper Sec. Simulation Tasks): Task I plus rectangular obstacles 20 m long and 5 m wide
# along the walls on both sides of the pipe. Each obstacle is given by its centre, length (along the
# pipe), width and heading in degrees; they touch the wall and narrow the pipe to 25 m.
name: task2
width: 30.0
centerline: [[-60.0, 0.0], [70.0, 0.0], [70.0, 50.0], [150.0, 50.0], [150.0, 0.0], [280.0, 0.0]]
goal: [240.0, 0.0]
leader_start: {position: [18.0, 0.0], heading_deg: 0.0}
follower_start: {position: [1.0, 0.0], heading_deg: 0.0}
obstacles:
  - {center: [40.0, 12.5], length: 20.0, width: 5.0, heading_deg: 0.0}
  - {center: [57.5, 25.0], length: 20.0, width: 5.0, heading_deg: 90.0}
  - {center: [110.0, 37.5], length: 20.0, width: 5.0, heading_deg: 0.0}
  - {center: [110.0, 62.5], length: 20.0, width: 5.0, heading_deg: 0.0}
  - {center: [162.5, 25.0], length: 20.0, width: 5.0, heading_deg: 90.0}
  - {center: [200.0, -12.5], length: 20.0, width: 5.0, heading_deg: 0.0}
