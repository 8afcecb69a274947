import sys

from stitchmesh.stages.tessellate.cli import main

sys.exit(main())
