# Sub-optimal expert as the paper describes it (Sec. Performance): after turns the leader swings around
# the middle of the pipe; the follower's distance to the leader swings (here ~11-23 m on Task I) and its
# heading oscillates. With a random swing phase per episode (and exploration_epsilon) it completes ~80% of Task I and ~45% of
# Task II episodes; demonstration sets keep completed episodes only. Raise the amplitudes to grade it worse.
name: suboptimal
lookahead: 12.0
gain: 0.6
leader_swing: {amplitude: 6.0, wavelength: 60.0, decay: 60.0}     # m, m, m (decays after each bend)
follower_swing: {amplitude: 3.0, wavelength: 90.0, decay: null}    # constant weave
exploration_epsilon: 0.03  # random executed action while recording; the expert action is recorded (DART)
