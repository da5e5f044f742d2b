# The interval of a seed mean in the report (magaisil/report/robust.py): the claims' thresholds are judged on it.
# t          - Student's t, mean +- t_{n-1} s / sqrt(n) (Welch's for a difference of two rows' means): the default.
#              Coverage of a nominal 95 % interval at 10 seeds (magaisil/report/coverage.py, 4000 draws):
#              0.947 for normal seeds, 0.94 for left-skewed ones.
# percentile - rliable's stratified percentile bootstrap (Agarwal et al. 2021), what the reports committed
#              before this option show: 0.90 at 10 seeds for normal seeds, 0.88-0.89 for left-skewed ones.
# The IQM's interval and the probability of improvement stay rliable's stratified bootstrap either way.
mean_interval: t
