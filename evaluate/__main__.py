"""`python -m evaluate` is `grasp-eval`."""

from evaluate.cli import main

raise SystemExit(main())
