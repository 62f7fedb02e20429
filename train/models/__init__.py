"""The networks: the detector (torchvision Mask R-CNN), Y-Net, Q-Net and the peer baselines."""
