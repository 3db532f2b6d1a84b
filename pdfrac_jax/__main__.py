"""`python -m pdfrac_jax` is the `pdfrac` command."""

import sys

from .cli import main

sys.exit(main())
