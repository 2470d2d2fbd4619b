# Deposition demo (experiments/deposit.py). Every key is checked against DepositConfig.
defaults:
  - deposit_schema
  - _self_

hydra:
  run:
    dir: outputs/deposit/${now:%Y-%m-%d_%H-%M-%S}
