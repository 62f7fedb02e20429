"""Sub-commands of `grasp-eval`: each module defines `register(subparsers)` and sets `func` on its parser."""
