# Physics, sensing, termination and evaluation constants of the AUV formation world.
# Section names refer to ../shared/paper/magaisil-paper.tex.
dt: 1.0                 # s per env step; an expert run of Task I or II then takes ~217-221 steps
substeps: 2             # integration sub-steps per env step (exact yaw-rate update, chord of the arc)
max_steps: 600          # time limit (truncation); an expert run of Task III takes ~217-221 steps
num_followers: 1        # paper Sec. State Representation: one leader, one follower ("easily extended")
follower_spacing: 17.0  # m between consecutive spawn points of extra followers (Task I: leader 18, follower 1)
dynamics:
  surge_speed: 1.5      # m/s, constant surge: thruster fixed at 300 r/s (paper Sec. Action Space)
  nomoto_gain: 0.3      # K [1/s] of T*dr/dt + r = K*delta, ~2 m torpedo AUV
  nomoto_time: 1.0      # T [s]
  hull_radius: 1.0      # m, a hull this close to a wall or obstacle in any direction is a collision
# Rudder angle (deg) of the upper rudder per action; lower = -upper, left/right = 0 in 2D (paper Table I).
# Positive upper angle turns right (clockwise, negative yaw rate).
actions:
  names: [turn_left_1, turn_left_2, go_straight, turn_right_1, turn_right_2]
  upper_rudder_deg: [-14.0, -20.0, 0.0, 14.0, 20.0]
sonar:
  fov: [-60.0, 60.0]    # deg, detection range [-pi/3, pi/3] (paper Sec. State Representation)
  sectors: 6            # paper: 6 sectors
  beams: 600            # paper: 600 beams spread equally over the sectors
  max_range: 33.0       # m, paper: detection distance 33 m at most
  caster: sector        # sector (exact per-segment sector minimum) | beams (600-ray reference)
termination:
  min_wall_distance: 2.0        # d_L <= 2 or d_F <= 2 (paper Sec. Simulation Tasks, rule 1)
  min_leader_distance: 3.0      # g_F < 3 (rule 2)
  max_leader_distance: 33.0     # g_F > 33 (rule 2)
  max_heading_deviation_deg: 60.0  # |a_F| >= pi/3 (rule 3)
reward:                 # evaluation rewards, never used for learning (paper Sec. Evaluation Metrics)
  safe_distance: 17.3   # m, 15 / sin(60 deg)
  wall_scale: 8.65      # r_L = 1 - |d_L - 17.3| / 8.65
  follow_distance: 18.0 # m, r_F^c distance target
  follow_scale: 15.0    # r_F^c = -3|a_F|/pi + |1 - |g_F - 18| / 15|
  follower_track_weight: 0.5  # r_F = 0.5 r_F^c + 0.5 r_F^a
disturbance:            # off by default; the paper's Gazebo runs had none reported
  current_velocity: [0.0, 0.0]  # m/s, constant ocean current in the world frame
  current_noise_std: 0.0        # m/s, Gaussian noise on the current per step
  sonar_noise_std: 0.0          # m, Gaussian noise on each sector reading
