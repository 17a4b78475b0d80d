"""`python -m studies.frontier`: see the package's docstring."""

import sys

from studies.frontier import main

sys.exit(main())
