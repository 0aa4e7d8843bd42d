//! Scene-building helpers shared by the integration tests.

use spatialnav_scenes::geometry::Obb;
use spatialnav_scenes::{Category, Surface, TriMesh};

/// The surface of category index `category`, object `instance`, in `colour`.
pub fn surface(category: u8, instance: u32, colour: [u8; 3]) -> Surface {
    Surface {
        category: Category::from_index(category).unwrap(),
        instance,
        colour,
    }
}

/// A cube of half-size `r` around `centre`.
pub fn push_cube(mesh: &mut TriMesh, centre: [f64; 3], r: f64, s: Surface) {
    mesh.push_box(
        &Obb::from_corners(
            [centre[0] - r, centre[1] - r, centre[2] - r],
            [centre[0] + r, centre[1] + r, centre[2] + r],
        ),
        s,
    );
}
