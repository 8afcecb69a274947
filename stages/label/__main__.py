import sys

from stitchmesh.stages.label.cli import main

sys.exit(main())
