# What trains to a useful level in minutes on 2 CPU cores (measured: docs/train.md, "Presets and what they reach here").
# The detector is the probe's recipe from scratch: ResNet-18 with BatchNorm, layers 1-3 into a 128-channel FPN,
# 320x240 RGB-D input, small anchors, a short AdamW schedule with warm-up and cosine decay.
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
  # A 64-channel mask head trains a step 1.35x faster than torchvision's 256 (docs/train.md).
  mask_head_channels: 64
  optimizer: adamw
  lr: 0.002
  weight_decay: 0.0001
  scheduler: cosine
  warmup_steps: 40
  # float32 on every CPU: with native bfloat16 (a Zen 5 with AVX512-BF16) its validation mask AP@0.5 was lower in
  # each of four seeds (0.627 against 0.669 on average) for a step 1.16x faster. Batch 2 learned more per minute
  # than batch 4 (docs/train.md).
  cpu_amp: false
  channels_last: true
  batch_size: 2
  steps: 600
  log_every: 10
  val_every: 300
  checkpoint_every: 300
  val_limit: 120
  workers: 1
ynet:
  fc_width: 512
  label_sigma: 4.0
  # The crop follows the grasp (its diagonal in training, Q-Net's opening at inference), so one network serves any
  # camera height and image size; a fixed 56 px crop learned a little faster on the simulated scenes alone but
  # saw Jacquard's objects at half their training scale (docs/geometry.md).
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
  val_limit: 1500
  workers: 1
  # channels-last: a training step 1.4-1.6x faster on an AVX2-only CPU (Q-Net 1.3-1.6x, GR-ConvNet 1.3x)
  channels_last: true
qnet:
  # 128 px crops: large objects (Jacquard's ladder) carry grasps a few percent of their length wide.
  crop_size: 128
  optimizer: adam
  lr: 0.001
  batch_size: 32
  steps: 150
  log_every: 10
  val_every: 75
  checkpoint_every: 75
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
  val_every: 100
  checkpoint_every: 100
  workers: 1
  channels_last: true
grconvnet:
  input: rgbd
  crop_size: 224
  channel_size: 16
  optimizer: adam
  lr: 0.001
  batch_size: 8
  steps: 100
  log_every: 10
  val_every: 50
  checkpoint_every: 50
  val_limit: 20
  workers: 1
  channels_last: true
