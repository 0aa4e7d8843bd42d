//! glTF binary (`.glb`) files: labelled meshes, y-up on disk and z-up in memory.
