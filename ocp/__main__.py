"""``python -m ocp``: the ``ocp`` command."""

import sys

from ocp.experiments.cli import _entry

sys.exit(_entry())
