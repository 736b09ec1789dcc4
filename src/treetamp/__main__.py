"""`python -m treetamp`: the `treetamp` command (see treetamp.entry)."""
import sys

from treetamp.entry import main

if __name__ == "__main__":
    sys.exit(main())
