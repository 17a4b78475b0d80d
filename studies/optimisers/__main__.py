"""`python -m studies.optimisers`: see the package's docstring."""

import sys

from studies.optimisers import main

sys.exit(main())
