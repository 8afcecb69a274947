import sys

from stitchmesh.stages.remesh.cli import main

sys.exit(main())
