//! Pictures of a scene for observations: the egocentric software rasteriser.

pub mod raster;
