# @package _global_
# The paper's neural network (sklearn MLP): width, weight decay and step size, on unseen grip
# locations, under the safety gate (see hparams_search/svm.yaml).
defaults:
  - override /model: mlp
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: mlp_location
    params:
      model.params.hidden_layer_sizes: choice(16, 32, 64, 128)   # one hidden layer of this width
      model.params.alpha: tag(log, interval(1.0e-5, 1.0e-1))
      model.params.learning_rate_init: tag(log, interval(1.0e-4, 1.0e-2))
