# @package _global_
# The floor any learnt model must beat (total force and its rate -> logistic regression): its
# regularisation and whether the rate helps, on unseen grip locations, under the safety gate
# (see hparams_search/svm.yaml). A few seconds a trial: the quickest search to try.
defaults:
  - override /model: pressure_sum
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: pressure_sum_location
    params:
      model.params.C: tag(log, interval(1.0e-3, 100.0))
      model.params.rate: choice(true, false)
