# The optimal expert retuned for the REMUS 100 manoeuvring model (env=manoeuvring): the vehicle
# turns 3x tighter than the Nomoto default (11.9 m circle at 14 deg), lags its rudder and is directionally
# unstable, so with the Nomoto tuning (12 m lookahead, gain 0.6) the follower loses the leader's bearing at
# Task I's first square turn (9 % success). A longer lookahead starts the turns earlier and wider and a
# higher gain holds the unstable hull on its line (grid over lookahead 12-30 m x gain 0.3-1.5, Task I).
# Measured by the recorder on the shipped datasets (seed 0; tests/test_data_record.py checks these lines):
#   success: Task I 87 %, Task II 87 %, Task III 100 %
#   distance swing (g_F, 5th-95th percentile): Task I 10-20 m, Task II 10-20 m, Task III 12-20 m
name: optimal         # datasets/<task>_optimal_manoeuvring.pt (the dynamics suffix comes from env=)
lookahead: 25.0       # m ahead along the centerline
gain: 1.0             # desired yaw rate per rad of heading error [1/s]
leader_swing: null
follower_swing: null
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
