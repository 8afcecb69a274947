import sys

from stitchmesh.stages.yarn_relax.cli import main

sys.exit(main())
