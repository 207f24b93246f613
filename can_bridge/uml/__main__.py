"""``python -m can_bridge.uml``: run a command on vcan0 inside User-Mode Linux."""

import sys

from can_bridge.uml.runner import main

sys.exit(main())
