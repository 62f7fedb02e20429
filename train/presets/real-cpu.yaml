# Real images on 2 CPU cores: fine-tuning on a few dozen Cornell / Jacquard images (the development samples),
# usually from a simulation-trained bundle (`--set init=BUNDLE`, or `grasp-eval crossval --init cascade=BUNDLE`).
# The architectures are demo-cpu's, so its weights fit. The settings were chosen looking at fold 0 of the
# development samples' image-wise split (docs/crossval.md, "What the development samples decided").
detector:
  backbone: resnet18_fpn
  # Half of ResNet-18's width (stages 32-64-128): 600 steps train 1.5x faster and the detector infers about
  # 2x faster on 2 AVX2 cores, for box AP@0.5 0.754 against 0.768 on the 80 validation scenes (docs/train.md)
  backbone_width: 32
  input: rgbd
  image_size: [240, 320]
  norm: batch
  returned_layers: [1, 2, 3]
  # A 64-channel FPN, a 512-wide box head and one RoIAlign sample per bin: on the demo's scenes a float32 step
  # takes 0.84 s on a 2-core AVX2-only CPU against 3.80 s with 128 / 1024 / 2 (docs/train.md, "make demo on a
  # 2-core AVX2-only CPU").
  fpn_channels: 64
  box_head_width: 512
  roi_sampling_ratio: 1
  anchor_sizes: [[14, 20], [28, 40], [56, 80], [112, 160]]
  rpn_pre_nms_top_n_train: 600
  rpn_post_nms_top_n_train: 300
  rpn_pre_nms_top_n_test: 300
  rpn_post_nms_top_n_test: 100
  box_batch_size_per_image: 64
  mask_head_channels: 64
  train_scales: [0.75, 1.25]
  rotate90: true
  optimizer: adamw
  lr: 0.001
  weight_decay: 0.0001
  scheduler: cosine
  warmup_steps: 20
  cpu_amp: false  # float32 on every CPU, as demo-cpu's detector it starts from (docs/train.md, cpu_amp)
  batch_size: 2
  # 600 steps, not 200: at 200 it matched 13 of the 30 objects of the image-wise test folds (box AP@0.5
  # 0.06-0.45), at 600 23; at 600 the cascade hit 15 of 16 Cornell and 13 of 14 Jacquard test images against
  # 10 and 12, the Y-Net and Q-Net runs the same: one run, development figures that chose this length. On new
  # objects (object-wise) it scored 14/20 and 15/18 against 16/20 and 16/18: no gain there
  # (docs/crossval.md, "Three times the detector's fine-tuning")
  steps: 600
  log_every: 10
  val_every: 100
  checkpoint_every: 100
  workers: 1
ynet:
  fc_width: 512
  label_sigma: 4.0
  # The crop follows the grasp: the labelled rectangle's diagonal in training, Q-Net's opening at inference.
  crop_scale: grasp
  crop_min: 16
  optimizer: adam
  lr: 0.001
  weight_decay: 0.0001
  batch_size: 64
  steps: 200
  log_every: 10
  val_every: 100
  checkpoint_every: 100
  workers: 1
  # channels-last: a training step 1.4-1.6x faster on an AVX2-only CPU (Q-Net 1.3-1.6x, GR-ConvNet 1.3x)
  channels_last: true
qnet:
  # 128 px crops: Jacquard's large objects (a ladder 700 px long at 1024 px) carry grasps 25 px wide.
  crop_size: 128
  optimizer: adam
  lr: 0.001
  batch_size: 32
  steps: 300
  log_every: 10
  val_every: 150
  checkpoint_every: 150
  workers: 1
  channels_last: true
ggcnn2:
  input: depth
  crop_size: 224
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 400
  log_every: 10
  val_every: 200
  checkpoint_every: 200
  workers: 1
  channels_last: true
grconvnet:
  input: rgbd
  crop_size: 224
  channel_size: 16
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 300
  log_every: 10
  val_every: 150
  checkpoint_every: 150
  workers: 1
  channels_last: true
