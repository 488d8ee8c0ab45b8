//! The Ravens rig projects world points exactly where the reference formulas
//! put them (golden values from `scripts/golden_projection.py`, built from
//! PyBullet's own quaternions, and the table of the reference report).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design
#![allow(clippy::approx_constant)] // golden values are printed numbers, not constants

use nalgebra::Point3;
use ssr_geometry::{Camera, RavensView};

fn camera(name: &str) -> Camera {
    match name {
        "front" => Camera::ravens_realsense(RavensView::Front),
        "left" => Camera::ravens_realsense(RavensView::Left),
        "right" => Camera::ravens_realsense(RavensView::Right),
        "oracle" => Camera::ravens_oracle(),
        other => panic!("unknown camera {other}"),
    }
}

#[test]
fn projections_match_the_golden_table_to_a_thousandth_of_a_pixel() {
    let text = include_str!("data/projection_golden.json");
    let golden: serde_json::Value = serde_json::from_str(text).unwrap();
    let rows = golden["projections"].as_array().unwrap();
    assert_eq!(rows.len(), 32);
    for row in rows {
        let cam = camera(row["camera"].as_str().unwrap());
        let w: Vec<f64> = row["world"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let p = cam.project(&Point3::new(w[0], w[1], w[2])).unwrap();
        let (col, r, depth) = (
            row["col"].as_f64().unwrap(),
            row["row"].as_f64().unwrap(),
            row["depth"].as_f64().unwrap(),
        );
        assert!(
            (p.col - col).abs() < 1e-3
                && (p.row - r).abs() < 1e-3
                && (p.depth - depth).abs() < 1e-6,
            "{row}: got ({}, {}, {})",
            p.col,
            p.row,
            p.depth
        );
    }
}

/// The reference report's table (section 1.3), printed to 0.01 px.
#[test]
fn projections_match_the_reference_report() {
    #[rustfmt::skip]
    let table: [([f64; 3], [[f64; 3]; 4]); 6] = [
        ([0.5, 0.0, 0.0], [[320.0, 330.0, 0.88388], [320.0, 213.94, 1.02905], [320.0, 213.94, 1.02905], [320.0, 240.0, 1000.0]]),
        ([0.25, -0.5, 0.0], [[107.87, 240.0, 1.06066], [528.85, 163.21, 1.14268], [435.6, 466.69, 0.68816], [5.0, 82.5, 1000.0]]),
        ([0.75, 0.5, 0.0], [[638.2, 465.0, 0.70711], [59.3, 277.28, 0.91542], [261.93, 86.98, 1.36994], [635.0, 397.5, 1000.0]]),
        ([0.25, 0.5, 0.0], [[532.13, 240.0, 1.06066], [204.4, 466.69, 0.68816], [111.15, 163.21, 1.14268], [635.0, 82.5, 1000.0]]),
        ([0.75, -0.5, 0.0], [[1.8, 465.0, 0.70711], [378.07, 86.98, 1.36994], [580.7, 277.28, 0.91542], [5.0, 397.5, 1000.0]]),
        ([0.5, 0.0, 0.04], [[320.0, 318.1, 0.8556], [320.0, 201.56, 0.99841], [320.0, 201.56, 0.99841], [320.0, 240.0, 999.96]]),
    ];
    for (world, views) in table {
        for (name, [col, row, depth]) in ["front", "left", "right", "oracle"].into_iter().zip(views)
        {
            let p = camera(name).project(&Point3::from(world)).unwrap();
            assert!(
                (p.col - col).abs() < 0.051
                    && (p.row - row).abs() < 0.051
                    && (p.depth - depth).abs() < 1e-4,
                "{name} {world:?}: got ({}, {}, {})",
                p.col,
                p.row,
                p.depth
            );
        }
    }
}
