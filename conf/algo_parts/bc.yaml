# Behaviour-cloning settings (cross-entropy on demonstration pairs). Not part of MAGAIL / MAGAISIL as the
# paper states them: there bc_warmstart_steps stays 0; conf/variant/bc_assist.yaml switches BC on.
bc_warmstart_steps: 0       # BC steps on the demonstrations before any rollout
bc_lr: 0.001
bc_batch_size: 256
