"""``python -m apogee_ctl.cli``: the ``apogee-ctl`` command."""
import sys

from apogee_ctl.cli import main

sys.exit(main())
