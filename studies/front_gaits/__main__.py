"""`python -m studies.front_gaits`: see the package's docstring."""

import sys

from studies.front_gaits import main

sys.exit(main())
