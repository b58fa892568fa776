"""``python -m fleet``: the ``fleet`` command (:func:`fleet._entry.main`)."""

import sys

from fleet._entry import main

if __name__ == "__main__":
    sys.exit(main())
