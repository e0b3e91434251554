import sys

from telehaptic.cli import main

sys.exit(main())
