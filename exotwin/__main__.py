"""`python -m exotwin` is the `exotwin` command."""

import sys

from exotwin.cli import main

sys.exit(main())
