import sys

from pcrecon.cli import main

sys.exit(main())
