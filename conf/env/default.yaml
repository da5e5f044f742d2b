# Physics, sensing, termination and evaluation constants of the AUV formation world.
# Section names refer to ../shared/paper/magaisil-paper.tex.
dt: 1.0                 # s per env step; an expert run of Task I or II then takes ~217-221 steps
substeps: 2             # integration sub-steps per env step (exact yaw-rate update, chord of the arc)
max_steps: 600          # time limit (truncation); an expert run of Task III takes ~217-221 steps
num_followers: 1        # paper Sec. State Representation: one leader, one follower ("easily extended")
follower_spacing: 17.0  # m between consecutive spawn points of extra followers (Task I: leader 18, follower 1)
dynamics:
  model: nomoto         # nomoto (the default, below) | manoeuvring (REMUS 100 surge-sway-yaw, below; env=manoeuvring)
  surge_speed: 1.5      # m/s, constant surge: thruster fixed at 300 r/s (paper Sec. Action Space)
  nomoto_gain: 0.3      # K [1/s] of T*dr/dt + r = K*delta, ~2 m torpedo AUV
  nomoto_time: 1.0      # T [s]
  hull_radius: 1.0      # m, a hull this close to a wall or obstacle in any direction is a collision
  # Fossen (2011) M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = tau in surge, sway and yaw, for REMUS 100.
  # Coefficients: Prestero (2001), "Verification of a six-degree of freedom simulation model for the REMUS
  # autonomous underwater vehicle", MIT/WHOI MSc thesis, Tables 4.1-4.9 (as transcribed with Fossen's MSS
  # remus100 models); SI units, Prestero's sign convention (the model mirrors it into y-to-port).
  manoeuvring:
    mass: 30.48         # kg, Prestero Table 4.1 (W = m g, neutrally buoyant in the plane)
    iz: 3.45            # kg m^2, Prestero Table 4.1 (I_zz)
    x_udot: -0.93       # kg, added mass, Prestero Table 4.3
    y_vdot: -35.5       # kg, added mass, Prestero Table 4.3
    y_rdot: 1.93        # kg m, added mass, Prestero Table 4.3
    n_vdot: 1.93        # kg m, added mass, Prestero Table 4.3 (= y_rdot, symmetric M_A)
    n_rdot: -4.88       # kg m^2, added mass, Prestero Table 4.3
    x_uu: -1.62         # kg/m, axial drag X_u|u|, Prestero Table 4.2
    y_vv: -1310.0       # kg/m, cross-flow drag Y_v|v|, Prestero Table 4.2
    y_rr: 0.632         # kg m/rad^2, cross-flow drag Y_r|r|, Prestero Table 4.2
    y_uv: -28.6         # kg/m, body + fin lift Y_uv, Prestero Table 4.5/4.6 (combined)
    y_ur: 5.22          # kg/rad, added-mass cross term (X_udot, carried by C_A) + fin lift, Prestero (combined)
    n_vv: -3.18         # kg, cross-flow drag N_v|v|, Prestero Table 4.2
    n_rr: -94.0         # kg m^2/rad^2, cross-flow drag N_r|r|, Prestero Table 4.2
    n_uv: -24.0         # kg, Munk moment (Y_vdot - X_udot, carried by C_A) + body and fin lift, Prestero (combined)
    n_ur: -2.0          # kg m/rad, added-mass cross term (Y_rdot, carried by C_A) + fin lift, Prestero (combined)
    y_uudr: 9.64        # kg/(m rad), rudder lift Y_uu delta_r (force grows with u_r^2), Prestero Table 4.6
    n_uudr: -6.15       # kg/rad, rudder moment N_uu delta_r (the fins sit 0.64 m aft), Prestero Table 4.6
    # The paper's thruster setting (300 r/s, surge 1.5 m/s) is taken as the fixed thrust that holds 1.5 m/s
    # straight: T = -x_uu * 1.5^2. Prestero's 1500 rpm gives X_prop = 3.86 N (1.54 m/s here).
    propeller_thrust: 3.645   # N
    # Rudder: Fossen's remus100 saturates the tail rudder at 20 deg, so the paper's table (14 and 20 deg,
    # conf actions below) maps onto 70 % and 100 % of the vehicle's travel, none clipped.
    max_rudder_deg: 20.0
    # Fin servo: no published REMUS 100 figure found; a first-order lag of 0.5 s with a 30 deg/s rate limit
    # (typical small-AUV fin servos) is our assumption: a full swing -20 -> +20 deg then takes ~1.4 s.
    rudder_time_constant: 0.5   # s
    max_rudder_rate_deg: 30.0   # deg/s
    # RK4 sub-steps per env step (h = 0.2 s): tests/test_envs_manoeuvring.py checks this against a float64
    # solve_ivp reference (turning circle within 0.1 %); the sway drag's stiffness bounds h near 0.3 s.
    substeps: 5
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
start:                  # offsets of each AUV's start, drawn per AUV at every reset (docs/world.md, "Starts")
  lateral: 0.0          # m, uniform in [-lateral, lateral] across the centerline; 0: the paper's fixed start
  heading_deg: 0.0      # deg, uniform in [-heading_deg, heading_deg] from the task's start heading
