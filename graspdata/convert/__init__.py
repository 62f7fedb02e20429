"""Converters into the unified format. Each module with a `KIND` is one `graspdata convert KIND` command."""
