"""stitchmesh: polygon garment meshes to stitch meshes and yarn-level knitted models.

The pipeline stages live in ``stitchmesh.stages``, the file schema in ``stitchmesh.formats``
and numerics shared by several stages in ``stitchmesh.numerics``.
"""

__version__ = "0.1.0"
