"""`python -m train` is `grasp-train` (and `torchrun -m train` its data-parallel form)."""

from train.cli import main

raise SystemExit(main())
