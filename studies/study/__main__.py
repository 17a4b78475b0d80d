"""`python -m studies.study`: see the package's docstring."""

import sys

from studies.study import main

sys.exit(main())
