"""`python -m studies.routes`: see the package's docstring."""

import sys

from studies.routes import main

sys.exit(main())
