"""train: models, data loading, configs and presets, the training loop, checkpoints and bundles.

Imports `graspdata` only (docs/train.md)."""
