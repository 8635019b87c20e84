# @package _global_
# The paper's full sizes (sections 3 and 4). The suspension half already runs at the paper's size
# by default (GA population 200 x 50 generations, 10 s of road at 1 ms); the vision half here needs
# a GPU for training in reasonable time.
data:
  image_size: 228
  originals_per_class: 500        # the paper does not say how many photos it collected
augment:
  train_per_class: 7500           # 30 000 training samples
  val_per_class: 2500             # 10 000 validation samples
autoencoder:
  hidden: 512                     # keeps the tied W (228*228*3 x 512) and Adam state under ~1.3 GB
  epochs: 3
  batch_size: 128
  init_samples: 512               # principal directions from 512 x 228^2 x 3 floats (~0.3 GB a copy)
classifier:
  width: 1.0                      # Table 1: 64-64, 128-128, 256x3, 512x3, 512x3
  fc_width: 4096
  epochs: 3                       # ~700 iterations; Fig. 9 converges after ~300
  batch_size: 128                 # Table 1
  val_every: 50
