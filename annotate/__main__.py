"""`python -m annotate` is `grasp-annotate`."""

import sys

from annotate.cli import main

sys.exit(main())
