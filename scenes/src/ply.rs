//! PLY files: labelled point clouds and meshes, ASCII and binary.
