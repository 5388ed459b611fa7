"""``python -m ood_bench.cli`` runs the ``ood-bench`` command."""

import sys

from . import main

sys.exit(main())
