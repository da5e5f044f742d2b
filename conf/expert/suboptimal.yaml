# Sub-optimal expert as the paper describes it (Sec. Performance): after turns the leader swings around
# the middle of the pipe; the follower's distance to the leader swings and its heading oscillates. With a
# random swing phase per episode (and exploration_epsilon) it fails about a third of the runs of Tasks I and
# II (Task II's obstacles, 10 m from the centerline, cost it nothing) and none of Task III's; demonstration
# sets keep completed episodes only. Raise the amplitudes to grade it worse.
# Measured by the recorder on the shipped datasets (seed 0; tests/test_data_record.py checks these lines):
#   success: Task I 63 %, Task II 63 %, Task III 100 %
#   distance swing (g_F, 5th-95th percentile): Task I 12-21 m, Task II 12-21 m, Task III 12-19 m
name: suboptimal
lookahead: 12.0
gain: 0.6
leader_swing: {amplitude: 6.0, wavelength: 60.0, decay: 60.0}     # m, m, m (decays after each bend)
follower_swing: {amplitude: 3.0, wavelength: 90.0, decay: null}    # constant weave
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
