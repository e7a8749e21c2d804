//! Default regions fit the object: on a box of any size each default region is four fifths of
//! its face's half extents along the face's tangents (SPEC §6's margin, 0.04 m squares on the
//! 10 cm cube), so a scenario that only changes the object's size loads; a region size given
//! explicitly is used on every face and must fit each.

use crate::common;
use dexplan::scenario::Scenario;

fn regions_of(object: &str) -> Vec<dexplan::world::Region> {
    let text = format!("{object}[motion]\n[[motion.segment]]\nprimitive = \"S\"\n");
    let file = common::scenario_file("region_defaults", &text);
    Scenario::load(&file).unwrap().problem.task.regions.clone()
}

#[test]
fn default_regions_are_four_fifths_of_each_face() {
    let size = [0.14, 0.08, 0.06];
    let regions = regions_of("[object]\nsize_m = [0.14, 0.08, 0.06]\nmass_kg = 0.3\n");
    assert_eq!(regions.len(), 5);
    for r in &regions {
        // The face's half extent along a tangent, from the size and the axis-aligned tangent.
        let extent =
            |t: &nalgebra::Vector3<f64>| (0..3).map(|i| t[i].abs() * size[i] / 2.0).sum::<f64>();
        for k in 0..2 {
            let want = 0.8 * extent(&r.tangents[k]);
            assert!(
                (r.half_size[k] - want).abs() < 1e-12,
                "region {}: half size {} along tangent {k}, want {want}",
                r.id,
                r.half_size[k]
            );
        }
        // Centred on its face.
        let depth = extent(&r.normal);
        assert!(
            (r.center.coords - r.normal * depth).norm() < 1e-12,
            "region {}",
            r.id
        );
    }
}

#[test]
fn the_cube_keeps_the_papers_regions() {
    for r in regions_of("") {
        assert_eq!(r.half_size, [0.04, 0.04], "region {}", r.id);
    }
}

#[test]
fn an_explicit_size_is_used_on_every_face() {
    let regions = regions_of("[regions]\nhalf_size_m = [0.03, 0.02]\n");
    assert!(regions.iter().all(|r| r.half_size == [0.03, 0.02]));
    let text = "[object]\nsize_m = [0.14, 0.08, 0.06]\n[regions]\nhalf_size_m = [0.04, 0.04]\n\
                [motion]\n[[motion.segment]]\nprimitive = \"S\"\n";
    let e = Scenario::load(&common::scenario_file("region_explicit", text)).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("regions.half_size_m") && e.contains("larger"),
        "{e}"
    );
}
