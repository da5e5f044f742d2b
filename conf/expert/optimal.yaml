# Optimal scripted expert: privileged pure pursuit on the pipe's centerline, no swing.
name: optimal
lookahead: 12.0       # m ahead along the centerline
gain: 0.6             # desired yaw rate per rad of heading error [1/s]
leader_swing: null
follower_swing: null
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
