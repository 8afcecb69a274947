"""A stand-in for the pattern stage written with h5py alone (it imports nothing of stitchmesh):
every knit face becomes a purl face. It takes either the built-in stage's arguments
(INPUT --config C --scene S --output OUT, for `make PATTERN=...`) or INPUT OUTPUT (for a scene's
commands table), and writes its output atomically as the schema asks."""

import json
import os
import shutil
import sys
import tempfile

import h5py
import numpy as np


def main(argv: list[str]) -> int:
    if "--output" in argv:
        source, output = argv[0], argv[argv.index("--output") + 1]
    else:
        source, output = argv[0], argv[1]
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(output)), suffix=".h5")
    os.close(fd)
    shutil.copyfile(source, tmp)
    with h5py.File(tmp, "r+") as f:
        g = f["mesh"]
        names = [n.decode() if isinstance(n, bytes) else n for n in g["stitch_type_names"][()]]
        if "p" not in names:
            names.append("p")
            del g["stitch_type_names"]
            g.create_dataset("stitch_type_names", data=np.array(names, dtype=object),
                             dtype=h5py.string_dtype())
            if "stitch_type_colours" in g:
                colours = np.vstack([g["stitch_type_colours"][()], [[200, 60, 60]]]).astype(np.uint8)
                del g["stitch_type_colours"]
                g.create_dataset("stitch_type_colours", data=colours)
        types = g["face_stitch_type"][()]
        types[types == names.index("k")] = names.index("p")
        g["face_stitch_type"][...] = types
        f.attrs["stage"] = "pattern"
        f.attrs["stage_parameters"] = json.dumps({"all": "purl"})
        f.attrs["input"] = source
        f.attrs["software"] = "purl-all 1.0"
    os.replace(tmp, output)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
