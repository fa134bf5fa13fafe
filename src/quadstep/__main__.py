import sys

from quadstep.cli import main

sys.exit(main())
