"""``python -m groundstation.cli``: the ``b2gs`` command."""

import sys

from groundstation.cli.main import main

sys.exit(main())
