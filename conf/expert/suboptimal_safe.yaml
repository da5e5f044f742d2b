# A sub-optimal but safe expert: the paper's symptoms, smaller, so that it completes
# >= 95 % of its runs. After each bend the leader swings around the middle of the pipe (4 m, decaying over
# 60 m; the sub-optimal expert's 6 m cost it a third of its runs) and the follower weaves (1.5 m, decaying
# over 90 m after each bend), so its distance to the leader and its heading oscillate after turns.
# Chosen from a grid over the swing amplitudes, wavelengths and decays (leader 3-7 m, follower 1-5 m; 150-400
# episodes each, seed 0): follower weaves over 2 m, or constant ones, end runs on the heading-deviation rule,
# leader swings over 4 m on the wall rule. Over 400 episodes per task (seed 0, exploration_epsilon 0.03):
#   400-episode success: Task I 97 %, Task II 97 %, Task III 100 % (optimal 98/98/100, sub-optimal 76/76/99)
#   eval return (completed runs, leader / follower): Task I 156.4 / 148.6 (optimal 168.9 / 153.3, sub-optimal
#   148.1 / 128.9); per step 0.715 / 0.679 (optimal 0.778 / 0.706, sub-optimal 0.671 / 0.584)
# Measured by the recorder on the shipped datasets (seed 0; tests/test_data_record.py checks these lines):
#   success: Task I 91 %, Task II 91 %, Task III 100 %   (39 and 43 runs for 20 completed: a small sample)
#   distance swing (g_F, 5th-95th percentile): Task I 11-21 m, Task II 11-21 m, Task III 13-17 m
name: suboptimal_safe
lookahead: 12.0
gain: 0.6
leader_swing: {amplitude: 4.0, wavelength: 60.0, decay: 60.0}     # m, m, m (decays after each bend)
follower_swing: {amplitude: 1.5, wavelength: 150.0, decay: 90.0}  # m, m, m (decays after each bend)
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
