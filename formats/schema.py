"""Names, codes and the version of the schema (see formats/SCHEMA.md)."""

SCHEMA_NAME = "stitchmesh"
SCHEMA_VERSION = "2.0.0"
SCHEMA_MAJOR = 2
READABLE_MAJORS = (1, 2)     # 1.x labelled and stitch-mesh files stay readable

KIND_LABELLED = "labelled-mesh"
KIND_STITCH = "stitch-mesh"
KIND_YARN = "yarn-model"
KINDS = (KIND_LABELLED, KIND_STITCH, KIND_YARN)

# edge_label codes
EDGE_UNLABELLED = 0
EDGE_WALE = 1
EDGE_COURSE = 2
EDGE_LABEL_NAMES = {EDGE_UNLABELLED: "unlabelled", EDGE_WALE: "wale", EDGE_COURSE: "course"}

# edge_flags bits
FLAG_MISMATCH = 1  # course edge that is the top (or the bottom) of both its faces (paper 4.4)
FLAG_SEAM = 2      # wale edge marked to carry the increases and decreases of its face (5.2)
FLAG_CABLE = 4     # course edge marked as a cable edge (4.5); shift/order in edge_cable_*

# side of each face slot in the canonical face order [bottom.., right wale, top.., left wale]
SIDE_BOTTOM = 0
SIDE_RIGHT_WALE = 1
SIDE_TOP = 2
SIDE_LEFT_WALE = 3
SIDE_NAMES = {SIDE_BOTTOM: "bottom", SIDE_RIGHT_WALE: "right wale", SIDE_TOP: "top",
              SIDE_LEFT_WALE: "left wale"}

MESH_GROUP = "mesh"
INPUT_MESH_GROUP = "input_mesh"
YARN_GROUP = "yarns"

# face shape codes of the VTK views (cell array "shape"): bottom-top course edge counts
SHAPE_NAMES = ("1-1", "1-2", "1-3", "2-1", "3-1", "row end", "other")

# face arrays of the VTK views a picture can be coloured by (stitchmesh-render --color)
PICTURE_COLOURS = ("shape", "stitch_type", "row", "input_face", "bottom_count", "top_count",
                   "stretch_area", "stretch_course", "stretch_wale",
                   "yarn", "yarn_stitch")   # the last two: yarn-model files, yarns as tubes

UNITS = ("m", "cm", "mm", "in", "unitless")
MAX_COORDINATE = 1e9         # |coordinate| of any vertex or control point, in scene units
REBUILD_TOLERANCE = 1e-6     # of the input mesh's size: vertices rebuilt from their weights
MAX_CABLE_SHIFT = 32         # stitches a cable edge moves its loop (stored as int8)
MAX_RATIO = 1e6              # largest stretch ratio a face may record

# yarn group (2.0): names of the codes in yarn_kind and point_role
YARN_KIND_NAMES = ("row", "cable", "tied", "mismatch")
POINT_ROLE_NAMES = ("stitch", "cable", "end")
MAX_OFFSET = 1e3             # |normal offset| of a control point, in yarn radii

# Attributes the schema defines (SCHEMA.md), name -> (type, required). Types: "text" a string,
# "json" a string holding a JSON object, "flag" an integer 0 or 1, "names" a 1-D array of
# strings. Readers check every one present against its type before using any, so a value of
# another type or shape (an array where a string belongs, NaN where a flag belongs) is one
# refusal naming the attribute; tests/test_corruption_attributes.py corrupts each entry.
ROOT_ATTRIBUTE_TYPES = {
    "schema": ("text", True),
    "schema_version": ("text", True),
    "kind": ("text", True),
    "stage": ("text", True),
    "stage_parameters": ("json", True),
    "input": ("text", True),
    "input_sha256": ("text", False),
    "created": ("text", True),
    "software": ("text", True),
    "units": ("text", True),
    "scene": ("text", False),
    "vertex_parent_exact": ("flag", False),
    "yarn_embedding_exact": ("flag", False),
}
YARN_ATTRIBUTE_TYPES = {
    "curve": ("text", True),
    "yarn_kind_names": ("names", True),
    "point_role_names": ("names", True),
}
# Keys of stage_parameters that readers use, key -> (type, low, high): "int" an integer from
# low to high (not a bool), "folders" a list of strings. Other keys are the writer's own record.
RECORDED_PARAMETERS = {
    "samples": ("int", 1, 64),          # yarn-gen: curve samples per interval of the .vtp view
    "stitch_types": ("folders", None, None),   # pattern, yarn-gen: extra stitch-type folders
}
