# env=manoeuvring: the REMUS 100 surge-sway-yaw model instead of Nomoto; everything else is
# conf/env/default.yaml. The same as env.dynamics.model=manoeuvring.
defaults:
  - default
  - _self_

dynamics:
  model: manoeuvring
