import sys

from jaxmps.cli import main

sys.exit(main())
