"""``python -m hfcosim.hil hil|emulate|control CONFIG ...``: the ``hfcosim`` command itself."""

import sys

__all__: list[str] = []

from ..cli import main

sys.exit(main())
