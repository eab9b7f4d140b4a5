"""``python -m gyrover`` is the same as ``gyrover``."""

import sys

from gyrover.cli import main

sys.exit(main())
