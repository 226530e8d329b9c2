import sys

from fesed.cli import main

sys.exit(main())
