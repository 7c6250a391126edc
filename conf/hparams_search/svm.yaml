# @package _global_
# The paper's SVM: C, the RBF width and the normalisation, on unseen grip locations, under the
# safety gate (conf/hydra/sweeper/gripnet_optuna.yaml; pip install "gripnet[search]"):
#   gripnet-train hparams_search=svm data=synthetic_paper data.time_subsample=10 eval.time_subsample=5
defaults:
  - override /model: svm
  - override /split: location
  - override /hydra/sweeper: gripnet_optuna

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: svm_location
    params:
      model.params.C: tag(log, interval(0.01, 100.0))
      model.params.gamma: tag(log, interval(1.0e-4, 1.0e-1))   # "scale" is 1 / n_features on standardised sensels
      model.params.normalization: choice(standard, minmax, per_frame)
