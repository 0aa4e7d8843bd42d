//! What a viewpoint of a real Matterport3D scan sees, from the scan's object boxes instead of
//! rendered views: the scans here have no mesh, but REVERIE's boxes say which objects each
//! viewpoint sees, and the scan's scene graph ([`ScanGraph`]) where they are.
//!
//! The text panorama lists, in each of the 8 directions around the agent's heading, the
//! objects its viewpoint saw during pre-exploration, nearest first, with their horizontal
//! distance to the triangulated position; structural objects (walls, floors, ceilings) are
//! left out, as the rendered panorama leaves them out.

use spatialnav_scenes::ssg::mp3d_scan::ScanGraph;
use spatialnav_scenes::ssg::Ssg;

use super::compass::{SeenObject, DIRECTIONS};
use super::object_names::ObjectNamer;
use super::spatial_map::sector;

/// The objects each viewpoint of a scan sees, by navigation-graph index (indices into the
/// graph's objects).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewpointObjects {
    seen: Vec<Vec<usize>>,
}

impl ViewpointObjects {
    /// The sightings of a scan graph: each object under every viewpoint that saw it.
    pub fn of(scan: &ScanGraph, graph: &spatialnav_scenes::NavGraph) -> Self {
        let mut seen = vec![Vec::new(); graph.len()];
        for (i, o) in scan.ssg.objects.iter().enumerate() {
            for vp in &o.seen_from {
                if let Some(v) = graph.index_of(vp) {
                    seen[v].push(i);
                }
            }
        }
        Self { seen }
    }

    /// The objects viewpoint `v` sees (none for an index the scan does not have).
    pub fn at(&self, v: usize) -> &[usize] {
        self.seen.get(v).map_or(&[], Vec::as_slice)
    }

    /// The non-structural objects viewpoint `v` sees, per direction around `heading`, nearest
    /// first (ties by id).
    pub fn panorama(
        &self,
        ssg: &Ssg,
        v: usize,
        agent: [f64; 3],
        heading: f64,
        names: &ObjectNamer,
    ) -> Vec<Vec<SeenObject>> {
        let mut out: Vec<Vec<SeenObject>> = vec![Vec::new(); DIRECTIONS.len()];
        for &i in self.at(v) {
            let o = &ssg.objects[i];
            if o.category.is_structural() {
                continue;
            }
            let p = o.obb.center;
            let k = DIRECTIONS
                .iter()
                .position(|d| *d == sector(agent, heading, p))
                .unwrap_or(0);
            out[k].push(SeenObject {
                instance: o.id,
                name: names.label(o.id, o.category, 1),
                distance: (p[0] - agent[0]).hypot(p[1] - agent[1]),
                pixels: 0,
            });
        }
        for objs in &mut out {
            objs.sort_by(|a, b| {
                a.distance
                    .total_cmp(&b.distance)
                    .then(a.instance.cmp(&b.instance))
            });
        }
        out
    }
}
