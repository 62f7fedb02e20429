"""tests/evaluate/stepcli.py as a graspkit command line (graspdata.commandline.run), for Steps: its SIGTERM
handling with the rest."""

from tests.evaluate.stepcli import command as main

__all__ = ["main"]
