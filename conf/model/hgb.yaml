# Gradient boosting (HistGradientBoostingClassifier) on the newest frame pooled to a grid of
# blocks plus its causal 1- and 5-frame differences.
name: hgb
kind: sklearn
window:
  k: 6          # frames t-5 .. t: the differences need t-1 and t-5
  stride: 1
params:
  pool: grid                # grid (blocks of the export grid) | regions (the layout's region map) | total
  grid: [4, 4]              # blocks per side for pool=grid (adaptive-pooling edges)
  frames: last              # pooled levels of the newest frame (all: every window frame; none)
  lags: [1, 5]              # newest minus the frame this many window steps earlier
  stability: false          # add each channel's std over the window
  max_iter: 200
  learning_rate: 0.1
  max_leaf_nodes: 15
  min_samples_leaf: 40      # neighbouring 100 Hz frames are near duplicates
  l2_regularization: 1.0
  early_stopping: false     # its random validation frames would leak through time
  n_threads: 1              # OpenMP threads (results do not depend on it); null: all cores
