"""``python -m cadgen`` is the ``cadgen`` command."""

import sys

from cadgen.cli import main

sys.exit(main())
