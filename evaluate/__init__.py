"""evaluate: the inference cascade, the rectangle metric from saved predictions, speed, ablations,
validation in PyBullet and reports. Imports `train` (bundles, models) and `graspdata`, never `annotate`."""
