import sys

from jcor.cli import main

sys.exit(main())
