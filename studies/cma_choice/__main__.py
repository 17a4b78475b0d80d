"""`python -m studies.cma_choice`: see the package's docstring."""

import sys

from studies.cma_choice import main

sys.exit(main())
