"""``python -m pcrecon.cli``; guarded so spawned worker processes can import it safely."""

import sys

from pcrecon.cli import main

if __name__ == "__main__":
    sys.exit(main())
