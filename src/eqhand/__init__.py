"""eqhand: a rotation-equivariant model from an RGB hand image to a 954-vertex 3D mesh.

Four stages (see ``eqhand.stages``): a C8 steerable-CNN encoder, a vector map from C8 regular
fields to SO(2) vectors, an SO(2)-equivariant 3D projection, and an SO(3)-equivariant EMLP
decoder. Rotating the input image rotates the output mesh about the camera axis.
"""

__version__ = "0.1.0"
