# Training (AdamW, cosine decay, early stopping on the validation loss). Sizes come from the profile.
epochs: ${profile.train_epochs}
batch_objects: 4             # objects per batch (a batch is objects x grasps)
grasps_per_object: ${profile.train_grasps}
repeats: ${profile.train_repeats}   # passes over the training objects per epoch
val_grasps: 1024             # fixed sample per validation object
lr: 0.003
weight_decay: 0.0001
patience: ${profile.train_patience}   # epochs without a better validation loss before stopping
rotation: vertical           # vertical (about the object's z) | so3 | none
xi_weight: 1.0
zeta_weight: 1.0
seed: ${seed}
device: auto                 # auto: cuda when present, else cpu
precision: auto              # auto: bf16 autocast on CUDA and on CPUs with bf16 instructions (AVX-512 BF16/AMX), else fp32
threads: 0                   # torch CPU threads (0 = torch default)
