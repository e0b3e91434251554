import sys

from telehaptic.cli.main import main

sys.exit(main())
