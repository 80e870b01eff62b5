# Dataset split by object (never by grasp), stratified by category. The protocol decides what the test set
# holds (docs/metrics.md): objects (the paper's: held-out instances), variants (whole structural variants
# never in training), categories (whole object kinds never in training). Held-out sets are fixed here,
# before any result (pre-registered): the most different variant of each category, three categories (mug
# added before its first run, so the held-out set carries pour: no category but the hammer carries pound,
# and holding the hammer out would leave pound untrained).
fractions: [0.7, 0.15, 0.15]   # train / val / test (variants, categories: train / val of the rest)
seed: ${seed}
split: objects                 # objects | variants | categories
holdout_variants:              # variants protocol: per category, the variant only the test set sees
  bottle: square
  can: food
  mug: d_handle
  wine_glass: coupe
  knife: bread
  scissors: kitchen
  screwdriver: stubby
  pan: paella
  spatula: slotted
  spoon: soup
  fork: salad
  hammer: mallet
  pen: marker
holdout_categories: [spatula, scissors, mug]   # categories protocol: the categories only the test set sees
