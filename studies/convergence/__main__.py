"""`python -m studies.convergence`: see the package's docstring."""

import sys

from studies.convergence import main

sys.exit(main())
