"""Converters into the unified format. Each module with a `KIND` is one `graspdata convert KIND` command."""

import logging

# A damaged TIFF becomes one SampleError line; tifffile's own log records about it would add more lines.
logging.getLogger("tifffile").setLevel(logging.CRITICAL)
