import sys

from canloop.cli import main

sys.exit(main())
