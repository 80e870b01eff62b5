# Dataset split by object (never by grasp), stratified by category.
fractions: [0.7, 0.15, 0.15]   # train / val / test
seed: ${seed}
