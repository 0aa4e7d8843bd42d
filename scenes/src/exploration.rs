//! Pre-exploration: the point cloud a SLAM reconstruction would give after visiting every
//! viewpoint, by ray casting against the scene mesh.
