import sys

from stitchmesh.stages.yarn_gen.cli import main

sys.exit(main())
