import sys

from sbaes.cli import main

sys.exit(main())
