"""`python -m studies.evolution`: see the package's docstring."""

import sys

from studies.evolution import main

sys.exit(main())
