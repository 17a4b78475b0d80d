"""`python -m studies.periodic`: see the package's docstring."""

import sys

from studies.periodic import main

sys.exit(main())
