# @package _global_
# Gradient boosting on pooled pressures and their causal differences: step size, tree size and
# regularisation, on unseen grip locations, under the safety gate (see hparams_search/svm.yaml).
defaults:
  - override /model: hgb
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: hgb_location
    params:
      model.params.learning_rate: tag(log, interval(0.02, 0.3))
      model.params.max_iter: int(interval(50, 400))
      model.params.max_leaf_nodes: tag(log, int(interval(7, 63)))
      model.params.min_samples_leaf: tag(log, int(interval(10, 200)))
      model.params.l2_regularization: tag(log, interval(1.0e-3, 10.0))
