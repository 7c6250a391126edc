# Leave one value of any manifest column out: split=group split.column=object (or session, site,
# glove, ... -- extra columns come from each recording's meta.json "columns", e.g. given with
# `gripnet import ... --meta session=s2`). Optionally within other columns.
kind: group
column: ???              # required: the column whose values are held out one at a time
within: []
seed: ${seed}            # unused by leave-one-out (nothing random) and left out of the hash
fold: 0
path: null
