# Hydra primary config: params.yaml (stored in Hydra's ConfigStore by roadsense.config as
# `roadsense_base`) with one preset from conf/preset/ layered on top.
defaults:
  - roadsense_base
  - preset: default
  - _self_
