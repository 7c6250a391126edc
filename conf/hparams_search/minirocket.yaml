# @package _global_
# MiniRocket features -> logistic regression: the regularisation and the longest dilation, on
# unseen grip locations, under the safety gate (see hparams_search/svm.yaml).
defaults:
  - override /model: minirocket
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: minirocket_location
    params:
      model.params.C: tag(log, interval(1.0e-4, 1.0))
      model.params.max_dilations_per_kernel: choice(8, 16, 32)
