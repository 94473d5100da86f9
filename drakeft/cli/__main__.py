"""``python -m drakeft.cli``: the ``drakeft`` command."""

import sys

from drakeft.cli.entry import main

sys.exit(main())
