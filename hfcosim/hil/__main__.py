"""``python -m hfcosim.hil hil|emulate|control CONFIG ...``: the ``hfcosim`` command itself."""

import sys

from ..cli import main

sys.exit(main())
