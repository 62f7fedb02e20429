"""graspdata: the unified HDF5 grasp format, its geometry, labels, splits and converters."""

__version__ = "0.1.0"
