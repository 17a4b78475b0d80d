"""`python -m studies.best_preset`: see the package's docstring."""

import sys

from studies.best_preset import main

sys.exit(main())
