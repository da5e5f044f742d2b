# Optimal scripted expert: privileged pure pursuit on the pipe's centerline, no swing. At Task I's square
# turns the follower still falls back and closes up (the leader turns first), so its distance to the leader
# ranges as widely there as the sub-optimal expert's; on Task III's 45/59 deg bends it stays at 16-18 m.
# Measured by the recorder on the shipped datasets (seed 0; tests/test_data_record.py checks these lines):
#   success: Task I 98 %, Task II 98 %, Task III 100 %
#   distance swing (g_F, 5th-95th percentile): Task I 13-22 m, Task II 13-22 m, Task III 16-18 m
name: optimal
lookahead: 12.0       # m ahead along the centerline
gain: 0.6             # desired yaw rate per rad of heading error [1/s]
leader_swing: null
follower_swing: null
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
