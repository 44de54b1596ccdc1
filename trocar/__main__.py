import sys

from trocar.cli import main

sys.exit(main())
