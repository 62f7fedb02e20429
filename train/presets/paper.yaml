# The paper's settings (TIM 2022): Xavier initialisation, Adam, learning rate 0.001, batch size 64; Mask R-CNN on a
# ResNet-50-FPN over RGB at the camera's resolution. Meant for a GPU (device auto picks CUDA, with AMP).
# Mask R-CNN at batch 64 does not fit one GPU: 8 images a step here (scale with torchrun; see docs/train.md).
detector:
  backbone: resnet50_fpn
  input: rgb
  norm: batch
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 20000
  warmup_steps: 500
  val_every: 1000
  checkpoint_every: 1000
  workers: 8
ynet:
  fc_width: 4096
  label_sigma: 0.0
  optimizer: adam
  lr: 0.001
  weight_decay: 0.0001
  batch_size: 64
  steps: 30000
  val_every: 1000
  checkpoint_every: 1000
  workers: 8
qnet:
  optimizer: adam
  lr: 0.001
  batch_size: 64
  steps: 20000
  val_every: 1000
  checkpoint_every: 1000
  workers: 8
ggcnn2:
  input: depth
  crop_size: 300
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 50000
  val_every: 1000
  checkpoint_every: 1000
  workers: 8
grconvnet:
  input: rgbd
  crop_size: 224
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 50000
  dropout: 0.1
  val_every: 1000
  checkpoint_every: 1000
  workers: 8
