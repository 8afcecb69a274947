import sys

from stitchmesh.stages.pattern.cli import main

sys.exit(main())
