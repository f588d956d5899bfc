"""``python -m service.cli``: the ``scalewatch`` command."""

import sys

from service.cli import main

sys.exit(main())
