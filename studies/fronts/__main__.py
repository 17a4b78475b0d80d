"""`python -m studies.fronts`: see the package's docstring."""

import sys

from studies.fronts import main

sys.exit(main())
