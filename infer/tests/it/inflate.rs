//! The inflation baseline: a disc gives the sphere whose silhouette it is;
//! every shape gives a closed, manifold, genus-0, outward, self-intersection
//! free mesh whose front silhouette is the input mask.

use crate::common;

use common::*;
use image::GrayImage;
use rdsr_infer::inflate::{inflate, InflateConfig, Regions};
use rdsr_infer::views::front_silhouette;

fn silhouette_iou(mask: &GrayImage, mesh: &rdsr_formats::Mesh) -> f64 {
    rdsr_formats::measure::metrics::mask_iou(&front_silhouette(mesh), &as_bools(mask))
}

#[test]
fn disc_gives_the_sphere_of_its_silhouette() {
    let r = 0.8;
    let mask = sphere_mask(r);
    let out = inflate(&mask, &InflateConfig::default()).unwrap();
    assert_closed_genus0(&out.mesh, 1);
    let radii: Vec<f64> = out.mesh.positions.iter().map(|p| p.length()).collect();
    let mean = radii.iter().sum::<f64>() / radii.len() as f64;
    let max_dev = radii.iter().map(|x| (x - r).abs()).fold(0.0, f64::max);
    let z_max = out.mesh.positions.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let z_min = out.mesh.positions.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    println!("disc: mean radius {mean:.5} (sphere {r}), max deviation {max_dev:.5}, z in [{z_min:.4}, {z_max:.4}], {} vertices", radii.len());
    assert!((mean - r).abs() < 0.0025 * r, "mean radius {mean}");
    assert!(max_dev < 0.02 * r, "max deviation {max_dev}");
    let iou = silhouette_iou(&mask, &out.mesh);
    println!("disc: silhouette IoU {iou:.4}");
    assert!(iou >= 0.97);
}

#[test]
fn shapes_are_closed_genus0_and_keep_their_silhouette() {
    let mut cases: Vec<(String, GrayImage)> =
        vec![("ellipse".into(), ellipse_mask()), ("L".into(), l_mask()), ("notch".into(), notch_mask())];
    for f in FIXTURES {
        cases.push((f.into(), load_l8(&format!("{f}.mask.png"))));
    }
    for (name, mask) in cases {
        let t = std::time::Instant::now();
        let out = inflate(&mask, &InflateConfig::default()).unwrap();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        assert_closed_genus0(&out.mesh, out.regions);
        let iou = silhouette_iou(&mask, &out.mesh);
        let hits = self_intersections(&out.mesh);
        println!(
            "{name}: {} regions, {} vertices, {} faces, silhouette IoU {iou:.4}, {hits} self-intersections, {ms:.1} ms",
            out.regions,
            out.mesh.positions.len(),
            out.mesh.faces.len()
        );
        assert_eq!(out.regions, 1, "{name}");
        assert_eq!(hits, 0, "{name}");
        assert!(iou >= 0.97, "{name}: IoU {iou}");
    }
}

#[test]
fn several_regions_and_holes() {
    let mask = two_discs_mask();
    let all = inflate(&mask, &InflateConfig::default()).unwrap();
    assert_eq!((all.regions, all.dropped_regions), (2, 0));
    assert_closed_genus0(&all.mesh, 2);
    assert_eq!(self_intersections(&all.mesh), 0);
    assert!(silhouette_iou(&mask, &all.mesh) >= 0.97);
    let largest = inflate(&mask, &InflateConfig { regions: Regions::Largest, ..Default::default() }).unwrap();
    assert_eq!((largest.regions, largest.dropped_regions), (1, 1));
    assert_closed_genus0(&largest.mesh, 1);
    // The larger disc is the left one.
    assert!(largest.mesh.positions.iter().all(|p| p.x < 0.0));
    // A hole is filled: the annulus inflates like the full disc.
    let ring = annulus_mask();
    let out = inflate(&ring, &InflateConfig::default()).unwrap();
    assert_closed_genus0(&out.mesh, 1);
    let filled = rdsr_infer::inflate::fill_holes(&ring);
    assert!(silhouette_iou(&filled, &out.mesh) >= 0.97);
    // Specks below the minimum region size are dropped; nothing left is an error.
    let speck = mask_from(|u, v| (u - 10.0).abs() < 1.0 && (v - 10.0).abs() < 1.0);
    assert!(inflate(&speck, &InflateConfig::default()).is_err());
}
