"""``python -m drake_crane.cli``: the ``drake-crane`` command."""

import sys

from drake_crane.cli.main import main

sys.exit(main())
