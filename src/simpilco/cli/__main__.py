"""``python -m simpilco.cli``: the same as the ``simpilco`` command."""

import sys

from simpilco.cli import main

sys.exit(main())
