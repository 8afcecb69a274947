import sys

from stitchmesh.stages.mesh_relax.cli import main

sys.exit(main())
