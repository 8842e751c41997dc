"""``python -m server.cli``: the ``traffic-rules`` command."""

import sys

from server.cli import main

sys.exit(main())
