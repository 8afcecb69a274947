import sys

from stitchmesh.stages.knitout.cli import main

sys.exit(main())
