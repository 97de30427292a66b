"""Robot description files (URDF/SDF) and tag textures, with helpers that locate them."""
