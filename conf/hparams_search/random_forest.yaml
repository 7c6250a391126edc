# @package _global_
# Random forest: size, leaf size (neighbouring 100 Hz frames are near duplicates) and features
# per split, on unseen grip locations, under the safety gate (see hparams_search/svm.yaml).
defaults:
  - override /model: random_forest
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: random_forest_location
    params:
      model.params.n_estimators: tag(log, int(interval(50, 400)))
      model.params.min_samples_leaf: tag(log, int(interval(1, 50)))
      model.params.max_features: choice(sqrt, log2)
