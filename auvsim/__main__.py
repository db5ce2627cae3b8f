import sys

from auvsim.cli.main import main

sys.exit(main())
